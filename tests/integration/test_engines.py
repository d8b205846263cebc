"""The exported guidance SSP in other co-simulation engines: libcosim, FMPy's SSP runner, ecos.

Each engine runs the archive with its fixed-step Jacobi algorithm at the scene's 0.5 ms macro
step; our master runs the same archive with the same algorithm (``engine_like``: outputs
sampled only after ``doStep``, inputs held over the step).  FMPy's runner starts every
connection at 0, so it runs the ``--target fmpy`` archive, whose connections carry deviations
from the consistent initial values; the other engines run that archive too.  The FMUs are the same files, so the engines can differ only
through what they do between steps; the trajectories must agree within the CS FMUs' stated
integrator tolerance.  An engine that cannot be installed is skipped with the command that
installs it (CI installs ``.[test]``, which has libcosimpy and ecospy; ecospy also needs the
system's ``libtbb.so.12``, Debian package ``libtbb12``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from cosim.assembly import builder
from cosim.cli import main
from cosim.config import scene
from cosim.core.events import contact_time
from cosim.errors import SimulationError
from cosim.export import engines, fmus, ssp, ssp_run
from cosim.units.fmu_cs import FmuCoSimulationUnit

STOP = 0.11  # [s] contact is at about 107 ms (Jacobi)
STEP = 5e-4  # [s] the scene's macro step
TIP, TARGET = "finger.tip_position", "target.position"
VARIABLES = [f"{port}_{c}" for port in (TIP, TARGET) for c in "xyz"]


@pytest.fixture(scope="module")
def guidance_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return ssp.export_ssp("guidance", tmp_path_factory.mktemp("engines") / "guidance.ssp")


@pytest.fixture(scope="module")
def fmpy_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``cosim export guidance --target fmpy`` (FMPy's reader validates it against the SSP 1.0 schemas)."""
    path = tmp_path_factory.mktemp("engines") / "guidance_fmpy.ssp"
    assert main(["export", "guidance", "--target", "fmpy", "--out", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def tolerance() -> tuple[float, float]:
    """The finger CS FMU's stated integrator tolerance (rtol, atol [m])."""
    with tempfile.TemporaryDirectory() as tmp:
        exported = fmus.export_assembly_fmus(builder.assemble(scene.load("guidance")), "cs2", Path(tmp))
    finger = next(f for f in exported if f.unit == "finger")
    return finger.rtol, finger.atol


@pytest.fixture(scope="module")
def contact_distance() -> float:
    """[m] centre distance at contact: the coil's and the magnet's contact radii (their parameter sets)."""
    psets = builder.Builder(scene.load("guidance"), None).psets
    return float(psets["coil"].values["contact_radius"] + psets["target"].values["contact_radius"])


@pytest.fixture(scope="module")
def reference(guidance_ssp: Path) -> engines.EngineRun:
    return engines.run("cosim", guidance_ssp, VARIABLES, STOP, STEP)


def _run(engine: str, ssp_path: Path) -> engines.EngineRun:
    try:
        return engines.run(engine, ssp_path, VARIABLES, STOP, STEP, isolated=True)
    except engines.EngineUnavailable as exc:
        pytest.skip(str(exc))


def _compare(run: engines.EngineRun, ref: engines.EngineRun, tol: tuple[float, float], dc: float) -> None:
    rtol, atol = tol
    np.testing.assert_allclose(run.time, ref.time, rtol=0, atol=1e-12)
    tip, tip_ref = engines.vector(run, TIP), engines.vector(ref, TIP)
    assert np.abs(tip - tip_ref).max() <= rtol * np.abs(tip_ref).max() + atol
    # contact from the positions (state and constant outputs, sampled alike by every engine)
    ct = contact_time(run.time, engines.distance(run, TIP, TARGET) - dc)
    ct_ref = contact_time(ref.time, engines.distance(ref, TIP, TARGET) - dc)
    assert 0.09 < ct_ref < 0.12
    # the tip closes in faster than 0.1 m/s at contact: a tip within the tolerance bounds the
    # contact time this tightly
    assert abs(ct - ct_ref) <= (rtol * np.abs(tip_ref).max() + atol) / 0.1


def test_libcosim(guidance_ssp, reference, tolerance, contact_distance) -> None:
    _compare(_run("libcosim", guidance_ssp), reference, tolerance, contact_distance)


def test_ecos(guidance_ssp, reference, tolerance, contact_distance) -> None:
    _compare(_run("ecos", guidance_ssp), reference, tolerance, contact_distance)


@pytest.mark.parametrize("engine", ["fmpy-ssp", "cosim", "libcosim", "ecos"])
def test_fmpy_target_archive(engine, fmpy_ssp, reference, tolerance, contact_distance) -> None:
    """The ``--target fmpy`` archive in FMPy's ``simulate_ssp`` (and in every other engine) against
    our master's Jacobi run of the default archive."""
    _compare(_run(engine, fmpy_ssp), reference, tolerance, contact_distance)


def test_fmpy_ssp_refuses_fmi3(tmp_path: Path) -> None:
    """FMPy's runner loads every FMU that is not FMI 1.0 as FMI 2.0: an FMI 3.0 archive is refused in one line."""
    pytest.importorskip("fmpy.ssp.simulation", reason="install: pip install fmpy")
    fmi3 = ssp.export_ssp("guidance", tmp_path / "g3.ssp", fmi="3", target="fmpy")
    with pytest.raises(engines.CosimError, match=r"is FMI 3\.0; FMPy's simulate_ssp .* --fmi 2"):
        engines.run("fmpy-ssp", fmi3, VARIABLES, STOP, STEP)


def test_fmpy_ssp_fails_because_it_starts_every_connector_at_zero(guidance_ssp: Path) -> None:
    """On the default archive FMPy's ``simulate_ssp`` fails: it never reads the FMUs' initial
    outputs and starts every connector at 0.0, so the magnetic block sees the coil and the magnet
    at one point (r = 0) in the first step, where the dipole law has no value.  The cause is
    checked independently."""
    try:
        run = engines.run("fmpy-ssp", guidance_ssp, VARIABLES, STOP, STEP)  # FMPy raises, never aborts
    except engines.CosimError as exc:  # an FMU refuses the non-finite input
        assert str(exc).startswith("fmpy-ssp: ")
    else:  # or it carries on with it
        assert not np.isfinite(engines.vector(run, TIP)).all()
    system = ssp_run.read(guidance_ssp)
    comp = next(c for c in system.components if c.name == "magnetics")
    unit = FmuCoSimulationUnit("magnetics", comp.fmu)
    names = [n for p in unit.inputs.values() for n in p.names]
    unit.set_inputs(np.array([comp.values[n] for n in names]))  # the archive's consistent start
    unit.initialize(0.0)
    try:
        assert np.isfinite(unit.outputs()).all()
        unit.set_inputs(np.zeros(unit.n_inputs))  # what FMPy's runner hands it in the first step
        try:
            y = unit.outputs()
        except SimulationError:  # the FMU refuses to evaluate there
            pass
        else:
            assert not np.isfinite(y).all()
    finally:
        unit.close()


def test_libcosim_step_is_integer_nanoseconds(guidance_ssp: Path) -> None:
    """A step that is not a whole number of nanoseconds is refused, not truncated (1e-4 s -> 0 in libcosimpy)."""
    pytest.importorskip("libcosimpy", reason="install: pip install 'libcosimpy>=0.0.6'")
    with pytest.raises(engines.CosimError, match="whole number of nanoseconds"):
        engines.run("libcosim", guidance_ssp, VARIABLES, 1e-9 * 3000.5 * 2, 1e-9 * 3000.5)
