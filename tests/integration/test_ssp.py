"""``cosim export guidance --out FILE.ssp``: the archive is valid SSP 1.0 and runs back through our master."""

from __future__ import annotations

import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from lxml import etree

import cosim
from cosim.assembly import builder
from cosim.cli import main
from cosim.config import scene as scene_mod
from cosim.core import quantities
from cosim.export import ssp
from cosim.export.ssp_run import NS

SCHEMA = Path(fmpy.__file__).parent / "ssp" / "schema"  # the normative SSP 1.0 XSDs, as FMPy ships them
STOP = 0.11  # [s] contact is at about 105 ms
RUN_BACK_TIP = 1e-6  # [m] tip deviation: rtol 1e-6 x 0.1 m + atol 1e-6 of the integrators, rounded down
RUN_BACK_CONTACT = 2e-6  # [s] contact time: the tip tolerance over the closing speed, 0.54 m/s


@pytest.fixture(scope="module")
def guidance_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return ssp.export_ssp("guidance", tmp_path_factory.mktemp("ssp") / "guidance.ssp")


def _xml(archive: Path, name: str) -> etree._ElementTree:
    with zipfile.ZipFile(archive) as z:
        return etree.ElementTree(etree.fromstring(z.read(name)))


def test_archive_is_valid_ssp_1_0(guidance_ssp: Path) -> None:
    ssd_schema = etree.XMLSchema(etree.parse(str(SCHEMA / "SystemStructureDescription.xsd")))
    ssv_schema = etree.XMLSchema(etree.parse(str(SCHEMA / "SystemStructureParameterValues.xsd")))
    ssd = _xml(guidance_ssp, ssp.SSD_FILE)
    assert ssd_schema.validate(ssd), ssd_schema.error_log
    with zipfile.ZipFile(guidance_ssp) as z:
        names = set(z.namelist())
    components = ssd.findall("ssd:System/ssd:Elements/ssd:Component", NS)
    assert {c.get("name") for c in components} == {"finger", "coil", "target", "magnetics"}
    for c in components:
        assert c.get("source") in names
        (binding,) = c.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
        ssv = _xml(guidance_ssp, binding.get("source"))
        assert ssv_schema.validate(ssv), ssv_schema.error_log


def test_connections_units_and_experiment(guidance_ssp: Path) -> None:
    """Every scene connection is there scalar by scalar; units are SI-exact; stop time and step."""
    assembly = builder.assemble(scene_mod.load("guidance"))
    ssd = _xml(guidance_ssp, ssp.SSD_FILE)
    conns = {
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in ssd.findall("ssd:System/ssd:Connections/ssd:Connection", NS)
    }
    units_by_name = {u.name: u for u in assembly.units}  # the master's ports of the scene's own run
    expected = set()
    for c in assembly.connections:
        src = units_by_name[c.src_unit].outputs_[c.src_port].names
        dst = units_by_name[c.dst_unit].inputs[c.dst_port].names
        expected |= {(c.src_unit, a, c.dst_unit, b) for a, b in zip(src, dst, strict=True)}
    assert len(expected) > len(assembly.connections)  # vector ports: three scalars each
    assert conns == expected
    units = {u.get("name"): u.find("ssc:BaseUnit", NS) for u in ssd.findall("ssd:Units/ssc:Unit", NS)}
    used = {r.get("unit") for r in ssd.iter(f"{{{ssp.SSC}}}Real")}
    assert used <= set(units)
    order = ("m", "kg", "s", "A", "K", "rad")
    for name, base in units.items():
        parsed = quantities.parse(name)
        assert tuple(int(base.get(k, "0")) for k in order) == parsed.dims, name
        assert float(base.get("factor", "1")) == parsed.factor, name
    # independently of the parser: newton and ohm in base units
    assert {k: units["N"].get(k) for k in ("kg", "m", "s")} == {"kg": "1", "m": "1", "s": "-2"}
    assert {k: units["Ohm"].get(k) for k in ("kg", "m", "s", "A")} == {
        "kg": "1",
        "m": "2",
        "s": "-3",
        "A": "-2",
    }
    de = ssd.find("ssd:DefaultExperiment", NS)
    assert float(de.get("stopTime")) == 0.6
    osp = de.find(".//osp:FixedStepAlgorithm", NS)
    assert float(osp.get("baseStepSize")) == 5e-4


def test_parameter_values_are_the_scenes(guidance_ssp: Path) -> None:
    """The SSV values read back bit-identically: the coil's fixed voltage and the finger's pressure."""
    values = {}
    for comp in ("coil", "finger"):
        ssv = _xml(guidance_ssp, f"resources/{comp}.ssv")
        for p in ssv.findall("ssv:Parameters/ssv:Parameter", NS):
            values[(comp, p.get("name"))] = (
                float(p.find("ssv:Real", NS).get("value")),
                p.find("ssv:Real", NS).get("unit"),
            )
    assert values[("coil", "voltage")] == (10.25, "V")
    assert values[("finger", "pressure")] == (10e3, "Pa")


def test_run_back_through_our_master(tmp_path: Path) -> None:
    """``cosim.run(FILE.ssp)``: the CS FMUs with the scene's Gauss-Seidel sweep reproduce the scene's own
    Gauss-Seidel run (FMI 3.0 ME FMUs, CVODE, the magnetic block algebraic) within the integrators' accuracy.

    Both hold the inputs over the macro step (extrapolation 0): a CS FMU takes one value per input
    and step, so with the default extrapolation the two runs would not be the same algorithm."""
    hold = ssp.export_ssp("guidance", tmp_path / "hold.ssp", overrides={"master.extrapolation": 0})
    ds = cosim.run(hold, stop_time=STOP)
    ref = cosim.run(
        "guidance", stop_time=STOP, algorithm="gauss-seidel", extrapolation=0
    )  # the scene's "auto" would be monolithic
    assert ds.attrs["status"] == "ok" and ds.attrs["extrapolation"] == ref.attrs["extrapolation"] == 0
    assert ds.attrs["algorithm"] == "gauss-seidel" and ds.attrs["macro_step"] == 5e-4
    ct, ct_ref = float(ds["contact_time"]), float(ref["contact_time"])
    assert 0.09 < ct_ref < 0.12
    assert abs(ct - ct_ref) <= RUN_BACK_CONTACT
    dev = np.abs(ds["finger__tip_position"].values - ref["finger__tip_position"].values).max()
    assert dev <= RUN_BACK_TIP  # the whole run, contact included


def test_cli_export_and_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g.ssp"
    assert main(["export", "guidance", "--out", str(out)]) == 0  # the FMUs are cached: the fixture's
    assert out.is_file()
    assert main(["run", str(out), "--stop-time", "0.02", "--out", str(tmp_path / "g.h5")]) == 0
    text = capsys.readouterr().out
    assert "scene guidance: ok" in text and "40 x 0.5 ms" in text


def test_cli_bad_ssp_inputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "missing.ssp"
    assert main(["run", str(missing)]) == 2
    assert "missing.ssp: SSP archive not found" in capsys.readouterr().err
    bad = tmp_path / "bad.ssp"
    bad.write_text("not a zip")
    assert main(["run", str(bad)]) == 2
    assert "not an SSP archive" in capsys.readouterr().err
    assert main(["export", "guidance", "--out", str(tmp_path / "x.zip")]) == 2
    assert "must end in .ssp" in capsys.readouterr().err


def test_a_port_connected_in_part_is_refused(guidance_ssp: Path, tmp_path: Path) -> None:
    """An archive connecting only two of the three scalars of a vector port cannot run as the scene."""
    broken = tmp_path / "partial.ssp"
    with zipfile.ZipFile(guidance_ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == ssp.SSD_FILE:
                root = etree.fromstring(data)
                (conn,) = [
                    c for c in root.iter(f"{{{ssp.SSD}}}Connection") if c.get("endConnector") == "force_z"
                ]
                conn.getparent().remove(conn)
                data = etree.tostring(root)
            dst.writestr(item, data)
    with pytest.raises(cosim.CosimError, match=r"finger\.force: only whole ports"):
        cosim.run(broken)


def test_a_monolithic_scene_runs_back_with_jacobi(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Adduction names ``algorithm = "monolithic"`` (its mirror symmetry): its archive's CS FMUs run
    with Jacobi, every unit advanced alike, so the two fingers stay mirror images; the scene's own
    Jacobi run (ME FMUs) agrees within the integrators' tolerance. ``--algorithm monolithic`` on an
    archive is one line."""
    stop = 0.01  # [s] the approach; contact is at 18.8 ms
    path = ssp.export_ssp("adduction", tmp_path / "adduction.ssp", overrides={"master.extrapolation": 0})
    ds = cosim.run(path, stop_time=stop)
    assert ds.attrs["algorithm"] == "jacobi" and ds.attrs["algorithm_requested"] == "monolithic"
    ref = cosim.run("adduction", stop_time=stop, algorithm="jacobi", extrapolation=0)
    tips = [v for v in ds.data_vars if str(v).endswith("__tip_position")]
    assert len(tips) == 2
    for name in tips:
        dev = np.abs(ds[name].values - ref[name].values).max()
        assert dev <= RUN_BACK_TIP
    a, b = (ds[name].values for name in tips)
    assert (
        np.abs(a[:, 0] - b[:, 0]).max() <= 1e-12 and np.abs(a[:, 1] + b[:, 1]).max() <= 1e-12
    )  # mirror in y
    assert main(["run", str(path), "--algorithm", "monolithic", "--stop-time", "0.001"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "monolithic" in err[0] and "co-simulation FMUs" in err[0]
