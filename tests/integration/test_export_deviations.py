"""Deviation ports of the exported FMUs (``cosim export --target fmpy``, docs/export.md).

An FMU with deviation ports takes ``delta_<input>`` and gives the model
``reference_<input> + delta_<input>``; each of its deviation outputs reads
``<output> - reference_<output>``.  Checked against the same block exported without them
(FMI 2.0 CS, the guidance scene's units at their consistent initial values): at zero deviations
the FMU sees exactly its references, away from zero it computes what the plain FMU computes at
the absolute inputs, directional derivatives carry over, and the FMU stays as strict about its
value references as the plain one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from cosim.assembly.builder import assemble
from cosim.config import scene as scene_mod
from cosim.export import fmus, ssp
from cosim.master.settings import apply_scene_settings

STEP = 5e-4  # the guidance scene's macro step [s]


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(plain FMUs, deviation FMUs, deviations) of the guidance scene, by unit."""
    sc = scene_mod.load("guidance")
    assembly = assemble(sc)
    initial = ssp.initial_inputs(assembly, apply_scene_settings(assembly.settings, sc.master))
    devs = ssp.deviations(assembly, initial)
    plain = fmus.export_assembly_fmus(assembly, "cs2", tmp_path_factory.mktemp("plain"))
    coded = fmus.export_assembly_fmus(assembly, "cs2", tmp_path_factory.mktemp("coded"), devs)
    return {e.unit: e for e in plain}, {e.unit: e for e in coded}, devs


def _open(e: fmus.ExportedFMU, tmp: Path) -> tuple[Any, dict[str, int]]:
    md = fmpy.read_model_description(str(e.path))
    unzipped = fmpy.extract(str(e.path), str(tmp / f"{e.path.parent.name}-{e.unit}"))
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier=e.model_identifier, instanceName=e.unit
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _close(*slaves: Any) -> None:
    for fmu in slaves:
        fmu.terminate()
        fmu.freeInstance()


def test_the_deviation_fmus_validate_and_name_their_ports(pair: Any) -> None:
    plain, coded, devs = pair
    for unit, (inputs, outputs) in devs.items():
        md = fmpy.read_model_description(str(coded[unit].path))
        assert fmpy.validation.validate_fmu(str(coded[unit].path)) == []
        names = {v.name: v for v in md.modelVariables}
        for n, ref in inputs.items():
            assert n not in names and names[f"delta_{n}"].causality == "input"
            assert float(names[f"delta_{n}"].start) == 0.0
            p = names[f"reference_{n}"]
            assert (p.causality, p.variability, float(p.start)) == ("parameter", "fixed", ref)
        for n in outputs:
            assert names[n].causality == names[f"delta_{n}"].causality == "output"
            assert names[f"delta_{n}"].unit == names[n].unit
    assert set(devs) == {"finger", "coil", "target", "magnetics"}


def test_magnetics_with_deviations_computes_the_plain_outputs(pair: Any, tmp_path: Path) -> None:
    plain, coded, devs = pair
    inputs, outputs = devs["magnetics"]
    a, vr_a = _open(plain["magnetics"], tmp_path)
    b, vr_b = _open(coded["magnetics"], tmp_path)
    try:
        names = list(inputs)
        outs = [n for p in plain["magnetics"].outputs for n in p.variables]
        u0 = np.array([inputs[n] for n in names])
        a.setReal([vr_a[n] for n in names], list(u0))
        # zero deviations: the model sees its references, bit for bit
        y_a = np.array(a.getReal([vr_a[n] for n in outs]))
        assert np.array_equal(np.array(b.getReal([vr_b[n] for n in outs])), y_a)
        rng = np.random.default_rng(13)
        du = 1e-3 * rng.standard_normal(len(names)) * np.maximum(np.abs(u0), 1e-2)
        du[names.index("coil_current")], du[names.index("coil_moment")] = 0.3, 0.05  # the coil on [A, A m2]
        a.setReal([vr_a[n] for n in names], list(u0 + du))
        b.setReal([vr_b[f"delta_{n}"] for n in names], list(du))
        y_a = np.array(a.getReal([vr_a[n] for n in outs]))
        y_b = np.array(b.getReal([vr_b[n] for n in outs]))
        np.testing.assert_allclose(y_b, y_a, rtol=1e-12, atol=1e-15)  # u0 + du rounds differently
        for n, ref in outputs.items():
            (d,) = b.getReal([vr_b[f"delta_{n}"]])
            assert d == b.getReal([vr_b[n]])[0] - ref
        assert b.getReal([vr_b[f"delta_{n}"] for n in names]) == list(du)  # reads back what was set
        # directional derivatives: d/d delta = d/d reference = d/d input of the plain FMU
        force = [n for n in outs if n.startswith("coil_force_")]
        for n in ("coil_position_x", "coil_moment", "target_position_z"):
            da = a.getDirectionalDerivative([vr_a[o] for o in force], [vr_a[n]], [1.0])
            assert np.abs(da).max() > 0, n
            for known in (f"delta_{n}", f"reference_{n}"):
                db = b.getDirectionalDerivative([vr_b[f"delta_{o}"] for o in force], [vr_b[known]], [1.0])
                np.testing.assert_allclose(db, da, rtol=1e-9, atol=1e-12)
        # as strict as before: outputs, deviation outputs and (after initialisation) references
        # are read-only, and a value reference past the table is an error
        top = max(vr_b.values())
        for vr in (vr_b["delta_coil_force_x"], vr_b["reference_coil_position_x"], top + 1):
            with pytest.raises(FMICallException):
                b.setReal([vr], [0.0])
        with pytest.raises(FMICallException):
            b.getReal([top + 1])
    finally:
        _close(a, b)


def test_finger_with_zero_deviations_steps_as_the_plain_finger(pair: Any, tmp_path: Path) -> None:
    """The finger at delta_force = 0 is the plain finger at force = its reference, bit for bit."""
    plain, coded, devs = pair
    inputs, _ = devs["finger"]
    a, vr_a = _open(plain["finger"], tmp_path)
    b, vr_b = _open(coded["finger"], tmp_path)
    try:
        a.setReal([vr_a[n] for n in inputs], list(inputs.values()))
        tip = [f"tip_position_{c}" for c in "xyz"]
        for k in range(20):
            a.doStep(k * STEP, STEP)
            b.doStep(k * STEP, STEP)
        y_a = a.getReal([vr_a[n] for n in tip])
        assert b.getReal([vr_b[n] for n in tip]) == y_a
        assert b.getReal([vr_b[f"delta_{n}"] for n in tip]) == [
            y - devs["finger"][1][n] for y, n in zip(y_a, tip, strict=True)
        ]
    finally:
        _close(a, b)
