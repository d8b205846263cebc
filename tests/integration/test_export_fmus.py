"""The exported FMUs of a scene (cosim.export.fmus): FMI 3.0 CS, FMI 2.0 CS, FMI 2.0 ME.

Each kind of the guidance scene's units is built once per session (cached by content hash in
``<fmu_dir>/export``).  The co-simulation FMUs run alone in FMPy against the model-exchange FMUs
through our master with the same inputs; every FMU passes FMPy's validator, needs only libc and
libm, round-trips its state through serialisation bit for bit and answers an unknown value
reference with an error status.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path
from typing import Any

import fmpy
import fmpy.validation
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.assembly.builder import Assembly, assemble
from cosim.config import scene as scene_mod
from cosim.export import fmus
from cosim.master import MasterSettings, global_tolerance
from cosim.units import FmuModelExchangeUnit

STEP = 5e-4  # the guidance scene's macro step [s]


@pytest.fixture(scope="session")
def guidance() -> Any:
    assembly = assemble(scene_mod.load("guidance"))
    yield assembly
    for unit in assembly.units:
        unit.close()


@pytest.fixture(scope="session")
def exported(
    guidance: Assembly, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, dict[str, fmus.ExportedFMU]]:
    out = {}
    for kind in fmus.KINDS:
        files = fmus.export_assembly_fmus(guidance, kind, tmp_path_factory.mktemp(kind))
        out[kind] = {e.unit: e for e in files}
    return out


def _slave(e: fmus.ExportedFMU, tmp: Path) -> Any:
    md = fmpy.read_model_description(str(e.path))
    unzipped = fmpy.extract(str(e.path), str(tmp / f"{e.kind}-{e.unit}"))
    cls = FMU3Slave if e.kind == "cs3" else (FMU2Slave if e.kind == "cs2" else FMU2Model)
    fmu = cls(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=e.model_identifier, instanceName=e.unit)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return fmu, vr


def _start(fmu: Any, kind: str) -> None:
    fmu.instantiate()
    if kind == "cs3":
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def test_every_unit_is_exported_with_the_master_port_names(guidance: Assembly, exported: Any) -> None:
    for kind in fmus.KINDS:
        assert set(exported[kind]) == {u.name for u in guidance.units}
        for unit in guidance.units:
            e = exported[kind][unit.name]
            assert [p.name for p in e.inputs] == list(unit.inputs)
            assert [p.name for p in e.outputs] == list(unit.outputs_)
            assert [p.unit for p in e.outputs] == [p.unit for p in unit.outputs_.values()]


def test_fmpy_validation_is_clean(exported: Any) -> None:
    for kind in fmus.KINDS:
        for e in exported[kind].values():
            assert fmpy.validation.validate_fmu(str(e.path)) == [], (kind, e.unit)


def test_shared_libraries_need_only_libc_and_libm(exported: Any, tmp_path: Path) -> None:
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf not found (Debian/Ubuntu: apt-get install binutils)")
    for kind in fmus.KINDS:
        for e in exported[kind].values():
            d = Path(fmpy.extract(str(e.path), str(tmp_path / f"{kind}-{e.unit}")))
            (lib,) = list((d / "binaries").glob("*/*.so"))
            text = subprocess.run(
                [readelf, "-d", str(lib)], capture_output=True, text=True, check=True
            ).stdout
            needed = {line.split("[")[1].split("]")[0] for line in text.splitlines() if "(NEEDED)" in line}
            assert needed <= {"libc.so.6", "libm.so.6"}, (kind, e.unit, needed)


def _master_alone(
    assembly: Assembly, name: str, fixed: dict[tuple[str, str], np.ndarray], stop: float
) -> Any:
    """The unit's model-exchange FMU alone through our master, integrated by CVODE at a
    tolerance (1e-10) far below the CS FMU's, so that the difference is the CS FMU's error."""
    block = assembly.blocks[name]
    unit = FmuModelExchangeUnit(
        name,
        assembly.fmus[name].path,
        parameters=dict(zip(block.names("params"), block.p0, strict=True)),
        initial_states=np.asarray(block.x0),
        rtol=1e-10,
    )
    settings = MasterSettings(algorithm="jacobi", step=STEP, stop_time=stop)
    try:
        return global_tolerance.run([unit], [], settings, fixed)
    finally:
        unit.close()


@pytest.mark.parametrize("kind", ["cs3", "cs2"])
def test_coil_cs_alone_matches_me_through_master(guidance: Assembly, exported: Any, kind: str) -> None:
    """Coil at the scene's fixed voltage: current and temperature over 50 ms (100 macro steps)."""
    stop = 0.05
    e = exported[kind]["coil"]
    cs = fmpy.simulate_fmu(
        str(e.path), stop_time=stop, output_interval=STEP, output=["current", "temperature"]
    )
    fixed = {k: v for k, v in guidance.fixed_inputs.items() if k[0] == "coil"}
    res = _master_alone(guidance, "coil", fixed, stop)
    i_me, T_me = res.outputs["coil.current"][:, 0], res.outputs["coil.temperature"][:, 0]
    assert len(cs) == len(i_me)
    scale = float(np.max(np.abs(i_me)))
    assert scale > 0.3  # the current rises to ~0.4 A within the window
    assert np.max(np.abs(cs["current"] - i_me)) <= 10 * e.rtol * scale
    assert np.max(np.abs(cs["temperature"] - T_me)) <= 10 * e.rtol * float(np.max(T_me))


@pytest.mark.parametrize("kind", ["cs3", "cs2"])
def test_finger_cs_alone_matches_me_through_master(guidance: Assembly, exported: Any, kind: str) -> None:
    """Finger at the scene's pressure, from its equilibrium, under a constant tip force of 50 mN
    along +y (a step load): tip position over 50 ms."""
    stop, load = 0.05, 0.05
    e = exported[kind]["finger"]
    cs = fmpy.simulate_fmu(
        str(e.path),
        stop_time=stop,
        output_interval=STEP,
        start_values={"force_y": load},
        output=["tip_position_x", "tip_position_y", "tip_position_z"],
    )
    fixed = {k: v for k, v in guidance.fixed_inputs.items() if k[0] == "finger"}
    fixed[("finger", "force")] = np.array([0.0, load, 0.0])
    fixed[("finger", "torque")] = np.zeros(3)
    res = _master_alone(guidance, "finger", fixed, stop)
    tip_me = res.outputs["finger.tip_position"]
    tip_cs = np.column_stack([cs[f"tip_position_{c}"] for c in "xyz"])
    moved = float(np.max(np.abs(tip_me - tip_me[0])))
    assert moved > 1e-4  # the load moves the tip by millimetres
    assert np.max(np.abs(tip_cs - tip_me)) <= 10 * e.rtol * float(np.max(np.abs(tip_me)))


@pytest.mark.parametrize("kind", ["cs3", "cs2"])
def test_state_round_trip_through_serialisation_is_bit_exact(
    exported: Any, kind: str, tmp_path: Path
) -> None:
    e = exported[kind]["finger"]
    fmu, vr = _slave(e, tmp_path)
    _start(fmu, kind)
    outs = [vr[n] for p in e.outputs for n in p.variables]
    get = fmu.getFloat64 if kind == "cs3" else fmu.getReal
    setv = fmu.setFloat64 if kind == "cs3" else fmu.setReal
    for k in range(10):
        fmu.doStep(k * STEP, STEP)
    state = fmu.getFMUState()
    blob = fmu.serializeFMUState(state) if kind == "cs3" else fmu.serializeFMUstate(state)
    fmu.freeFMUState(state)

    def run() -> np.ndarray:
        rows = []
        for k in range(10, 20):
            setv([vr["force_y"]], [0.02 * (k - 9)])  # changing inputs on the way
            fmu.doStep(k * STEP, STEP)
            rows.append(get(outs))
        return np.array(rows)

    first = run()
    restored = fmu.deserializeFMUState(blob) if kind == "cs3" else fmu.deSerializeFMUstate(blob)
    fmu.setFMUState(restored)
    fmu.freeFMUState(restored)
    setv([vr["force_y"]], [0.0])
    second = run()
    assert np.array_equal(first, second)
    assert not np.array_equal(first[0], first[-1])  # the outputs did change along the run
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("kind", fmus.KINDS)
def test_unknown_value_reference_is_an_error_status_and_time_is_readable(
    exported: Any, kind: str, tmp_path: Path
) -> None:
    e = exported[kind]["coil"]
    fmu, vr = _slave(e, tmp_path)
    _start(fmu, kind)
    get = fmu.getFloat64 if kind == "cs3" else fmu.getReal
    for bad in (len(vr) + 5, 2**32 - 1):
        with pytest.raises(FMICallException) as info:
            get([bad])
        assert info.value.status == 3  # fmi2Error / fmi3Error, not fatal, no crash
    if kind == "me2":
        fmu.enterContinuousTimeMode()
        fmu.setTime(0.125)
        assert get([vr["time"]]) == [0.125]
    else:
        fmu.doStep(0.0, 0.002)
        fmu.doStep(0.002, 0.002)
        assert get([vr["time"]]) == [0.004]
    fmu.terminate()
    fmu.freeInstance()


@pytest.mark.parametrize("kind", ["cs3", "cs2"])
def test_magnetics_fmu_equals_the_native_unit_with_its_jacobian(
    guidance: Assembly, exported: Any, kind: str, tmp_path: Path
) -> None:
    """Random element poses: outputs to 1e-12 relative, and the FMU's directional derivatives
    against CasADi's Jacobian of the native unit."""
    native = next(u for u in guidance.units if u.name == "magnetics")
    e = exported[kind]["magnetics"]
    fmu, vr = _slave(e, tmp_path)
    _start(fmu, kind)
    rng = np.random.default_rng(13)
    ins = [vr[n] for p in e.inputs for n in p.variables]
    outs = [vr[n] for p in e.outputs for n in p.variables]
    get = fmu.getFloat64 if kind == "cs3" else fmu.getReal
    setv = fmu.setFloat64 if kind == "cs3" else fmu.setReal
    for _ in range(3):
        u = rng.normal(size=len(ins)) * 0.02
        setv(ins, list(u))
        native.set_inputs(u)
        y_native, y_fmu = native.outputs(), np.array(get(outs))
        np.testing.assert_allclose(y_fmu, y_native, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(y_native))))
        jac = native.jacobian()
        seed = rng.normal(size=len(ins))
        sens = np.array(fmu.getDirectionalDerivative(outs, ins, list(seed)))
        np.testing.assert_allclose(sens, jac @ seed, rtol=1e-9, atol=1e-9 * float(np.max(np.abs(jac @ seed))))
    fmu.terminate()
    fmu.freeInstance()


def test_fixed_magnet_fmu_outputs_equal_the_constant_unit(guidance: Assembly, exported: Any) -> None:
    target = next(u for u in guidance.units if u.name == "target")
    for kind in ("cs3", "cs2"):
        e = exported[kind]["target"]
        names = [n for p in e.outputs for n in p.variables]
        res = fmpy.simulate_fmu(str(e.path), stop_time=2 * STEP, output_interval=STEP, output=names)
        assert np.array_equal(np.array([res[n][-1] for n in names]), target.outputs())


def test_finger_me2_integrated_by_fmpy_matches_me_through_master(guidance: Assembly, exported: Any) -> None:
    """The FMI 2.0 model-exchange finger integrated by FMPy's CVODE (rtol 1e-10) against the
    FMI 3.0 ME finger under our master, same step load as above: the derivatives are the same."""
    stop, load = 0.05, 0.05
    e = exported["me2"]["finger"]
    me2 = fmpy.simulate_fmu(
        str(e.path),
        stop_time=stop,
        output_interval=STEP,
        relative_tolerance=1e-10,
        start_values={"force_y": load},
        output=["tip_position_x", "tip_position_y", "tip_position_z"],
    )
    fixed = {k: v for k, v in guidance.fixed_inputs.items() if k[0] == "finger"}
    fixed[("finger", "force")] = np.array([0.0, load, 0.0])
    fixed[("finger", "torque")] = np.zeros(3)
    tip_me = _master_alone(guidance, "finger", fixed, stop).outputs["finger.tip_position"]
    tip_me2 = np.column_stack([me2[f"tip_position_{c}"] for c in "xyz"])
    assert np.max(np.abs(tip_me2 - tip_me)) <= 1e-7 * float(np.max(np.abs(tip_me)))
