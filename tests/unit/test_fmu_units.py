"""The FMU adapters on the Reference FMUs: refusals at load, port conversions, rollback, doStep outcomes, unpacking."""

from __future__ import annotations

import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.errors import CosimError, SimulationError
from cosim.master import Master, MasterSettings
from cosim.units import unpack
from cosim.units.fmi_vars import check_features
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.units.fmu_me import FmuModelExchangeUnit
from cosim.units.fmu_me_events import FmuEventUnit

DATA = Path(__file__).resolve().parents[1] / "data" / "reference-fmus"
STRINGS3 = ("String_input", "String_output", "Binary_input", "Binary_output")


def test_the_fast_model_exchange_unit_refuses_an_fmu_with_event_indicators():
    # it would integrate straight through the floor: h(3 s) = -43 m with status "ok"
    with pytest.raises(CosimError, match=r"FMU BouncingBall.fmu: 1 event indicators \(state events\)"):
        FmuModelExchangeUnit("ball", DATA / "fmi3" / "BouncingBall.fmu")
    with pytest.raises(CosimError, match="no continuous states"):
        FmuModelExchangeUnit("stair", DATA / "fmi3" / "Stair.fmu")
    with pytest.raises(CosimError, match="FMI 2.0"):
        FmuModelExchangeUnit("vdp", DATA / "fmi2" / "VanDerPol.fmu")


@pytest.mark.parametrize("cls", [FmuCoSimulationUnit, FmuEventUnit])
def test_string_and_binary_ports_are_refused_by_name_unless_ignored(cls):
    with pytest.raises(CosimError, match=r"FMU Feedthrough.fmu: String input 'String_input' .*ignore"):
        cls("ft", DATA / "fmi3" / "Feedthrough.fmu")
    unit = cls("ft", DATA / "fmi3" / "Feedthrough.fmu", ignore=STRINGS3)
    assert "String_input" not in unit.inputs and "Int8_input" in unit.inputs


def test_clocks_and_arrays_are_refused_by_name():
    def md(**var):
        v = SimpleNamespace(
            name="x", type="Float64", causality="output", unit=None, clocks=None, dimensions=[]
        )
        v.__dict__.update(var)
        impl = SimpleNamespace(modelIdentifier="m")
        return SimpleNamespace(fmiVersion="3.0", modelExchange=impl, coSimulation=impl, modelVariables=[v])

    with pytest.raises(CosimError, match="FMU m.fmu: clock variable 'x'"):
        check_features(md(type="Clock"), "FMU m.fmu", "co-simulation")
    with pytest.raises(CosimError, match="array variable 'x'"):
        check_features(md(dimensions=[3]), "FMU m.fmu", "co-simulation")
    with pytest.raises(CosimError, match="the unit 'furlong' of port 'x'"):
        check_features(md(unit="furlong"), "FMU m.fmu", "co-simulation")
    with pytest.raises(CosimError, match="FMI version 1.0"):
        check_features(SimpleNamespace(fmiVersion="1.0"), "FMU m.fmu", "co-simulation")


def _feedthrough(version: str = "fmi3") -> FmuCoSimulationUnit:
    ignore = STRINGS3 if version == "fmi3" else STRINGS3[:2]
    unit = FmuCoSimulationUnit("ft", DATA / version / "Feedthrough.fmu", ignore=ignore)
    unit.initialize(0.0)
    return unit


def _set(unit: FmuCoSimulationUnit, **values: float) -> np.ndarray:
    u = np.zeros(unit.n_inputs)
    u[unit.inputs["Enumeration_input"].slice] = 1.0  # Option has the items 1 and 2
    for name, value in values.items():
        u[unit.inputs[name].slice] = value
    unit.set_inputs(u)
    unit.step(unit.t, 0.1)
    y = unit.outputs()
    return {p: float(y[unit.outputs_[p].slice][0]) for p in unit.outputs_}


def test_integer_boolean_and_float32_inputs_convert_as_stated():
    unit = _feedthrough()
    y = _set(unit, Int8_input=2.6, UInt16_input=2.5, Boolean_input=0.7, Float32_continuous_input=0.1)
    assert y["Int8_output"] == 3.0 and y["UInt16_output"] == 2.0  # nearest, half to even
    assert y["Boolean_output"] == 1.0
    assert y["Float32_continuous_output"] == float(np.float32(0.1)) != 0.1
    assert _set(unit, Boolean_input=0.3)["Boolean_output"] == 0.0
    with pytest.raises(SimulationError, match="Int8_input.*outside the range of Int8"):
        _set(unit, Int8_input=128.0)
    with pytest.raises(SimulationError, match="UInt8_input.*outside the range of UInt8"):
        _set(unit, UInt8_input=-1.0)
    unit.close()


def test_start_values_must_name_settable_variables():
    with pytest.raises(CosimError, match="'v_min' is not a variable with a settable start value"):
        FmuCoSimulationUnit("ball", DATA / "fmi2" / "BouncingBall.fmu", {"v_min": 0.2})
    ball = FmuEventUnit("ball", DATA / "fmi2" / "BouncingBall.fmu", {"h": 2.0, "e": 0.5})
    ball.initialize(0.0)
    assert ball.outputs()[0] == 2.0
    ball.close()


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_model_exchange_rollback_across_a_bounce_is_bit_exact(version):
    ball = FmuEventUnit("ball", DATA / version / "BouncingBall.fmu")
    ball.initialize(0.0)
    for k in range(40):
        ball.step(k * 0.01, 0.01)
    saved = ball.save_state()
    ball.step(0.4, 0.1)  # the first bounce is at 0.4515 s
    first, events = ball.outputs(), ball.event_count
    assert first[1] > 0 and events == 1  # rising again
    ball.step(0.5, 0.7)
    ball.restore_state(saved)
    ball.step(0.4, 0.1)
    np.testing.assert_array_equal(ball.outputs(), first)
    ball.discard_state(saved)
    ball.close()


def test_time_events_of_an_fmu_without_states_fall_on_the_communication_points():
    stair = FmuEventUnit("stair", DATA / "fmi3" / "Stair.fmu")
    stair.initialize(0.0)
    counts = []
    for k in range(25):
        stair.step(k * 0.2, 0.2)
        counts.append(stair.outputs()[0])
    np.testing.assert_array_equal(counts, 1 + np.floor(0.2 * np.arange(1, 26) + 1e-9))
    assert stair.event_count == 5
    stair.close()


def test_an_fmu_that_cannot_roll_back_is_refused_by_the_algorithms_that_do():
    unit = FmuCoSimulationUnit("vdp", DATA / "fmi2" / "VanDerPol.fmu")
    unit.can_rollback = False  # as if the FMU did not declare canGetAndSetFMUstate
    for settings in (
        MasterSettings(algorithm="newton", step=0.01, stop_time=0.1),
        MasterSettings(algorithm="jacobi-iterated", step=0.01, stop_time=0.1),
        MasterSettings(algorithm="jacobi", step=0.01, stop_time=0.1, adaptive=True),
    ):
        with pytest.raises(CosimError, match="unit 'vdp' cannot roll back"):
            Master([unit], [], settings)
    # auto: explicit Gauss-Seidel for a CS unit; extrapolation starts at the order its points allow
    for algorithm, x in (("jacobi", 0), ("gauss-seidel", 0), ("auto", None), ("gauss-seidel", 2)):
        settings = MasterSettings(algorithm=algorithm, step=0.01, stop_time=0.1, extrapolation=x)
        r = Master([unit], [], settings).run()
        assert r.status == "ok" and r.stats["macro_steps"] == 10, (algorithm, r.message)
        assert r.stats["coupling_sweeps"] == 10, (algorithm, x)  # never a repeated (rolled back) sweep
    unit.close()


def test_a_discarded_step_and_a_termination_request_are_failures_and_early_returns_are_finished():
    unit = FmuCoSimulationUnit("vdp", DATA / "fmi3" / "VanDerPol.fmu")
    unit.initialize(0.0)
    real = unit._do_step
    unit._do_step = lambda *args: 2  # fmi3Discard
    with pytest.raises(SimulationError, match="doStep discarded the step"):
        unit.step(0.0, 0.01)
    calls = []

    def early(comp, t, h, keep, event, terminate, early_ref, last):
        calls.append((t, h))
        st = real(comp, t, min(h, 0.004), keep, event, terminate, early_ref, last)
        unit._early.value, unit._last.value = h > 0.004, t + min(h, 0.004)
        return st

    unit._do_step = early
    unit.step(0.0, 0.01)
    assert len(calls) == 3 and abs(sum(h for _, h in calls[-1:]) - 0.002) < 1e-15
    assert unit.t == 0.01

    def stop(comp, t, h, keep, event, terminate, early_ref, last):
        unit._terminate.value, unit._last.value = True, t
        return 0

    unit._do_step = stop
    with pytest.raises(SimulationError, match="requested termination"):
        unit.step(0.01, 0.01)
    unit.close()


def test_each_fmu_is_unpacked_once_by_its_sha256_and_a_changed_file_gets_its_own(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_UNPACK_DIR", str(tmp_path / "cache"))
    fmu = tmp_path / "Dahlquist.fmu"
    shutil.copy(DATA / "fmi3" / "Dahlquist.fmu", fmu)
    first = unpack.unpacked(fmu)
    assert first.name == unpack.sha256(fmu) and (first / "modelDescription.xml").is_file()
    (first / "marker-of-reuse").write_text("x")
    assert unpack.unpacked(fmu) == first and (first / "marker-of-reuse").exists()  # reused
    (first / unpack.MARKER).write_text("0" * 64)  # a marker that does not match: extracted afresh
    assert unpack.unpacked(fmu) == first and not (first / "marker-of-reuse").exists()
    shutil.copy(DATA / "fmi3" / "VanDerPol.fmu", fmu)  # the same path, other content
    assert unpack.unpacked(fmu) != first
    assert sorted(p.name for p in (tmp_path / "cache").iterdir()) == sorted([first.name, unpack.sha256(fmu)])


@pytest.mark.parametrize(
    ("fmu", "parameters", "stop"),
    [
        ("fmi2/VanDerPol.fmu", {}, 3.0),
        ("fmi2/Dahlquist.fmu", {"k": -50.0}, 2.0),  # diverges
        ("fmi3/VanDerPol.fmu", {}, 3.0),
        ("fmi3/Dahlquist.fmu", {"k": -50.0}, 2.0),  # diverges
    ],
)
def test_the_masters_fast_path_for_unconnected_units_gives_the_general_paths_result(
    monkeypatch, fmu, parameters, stop
):
    from cosim.master import cheap

    def run():
        unit = FmuCoSimulationUnit("u", DATA / fmu, parameters)
        r = Master([unit], [], MasterSettings(algorithm="jacobi", step=0.01, stop_time=stop)).run()
        unit.close()
        return r

    fast = run()
    monkeypatch.setattr(cheap, "applies", lambda m: False)
    general = run()
    assert fast.status == general.status and fast.message == general.message
    np.testing.assert_array_equal(fast.time, general.time)
    for key in general.outputs:
        np.testing.assert_array_equal(fast.outputs[key], general.outputs[key])
    same = ("macro_steps", "coupling_sweeps", "max_error_estimate", "smallest_step", "largest_step")
    assert {k: fast.stats[k] for k in same} == {k: general.stats[k] for k in same}
    assert (general.status == "failed") == ("k" in parameters)
