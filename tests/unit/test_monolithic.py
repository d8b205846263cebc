"""The monolithic algorithm (cosim.master.monolithic) and the choice ``algorithm = "auto"``.

The split oscillator (cosim.verification.linear) has the analytic solution
e^{-λt} (rotation by ωt) x(0): integrated as one CVODE system there is no
coupling error, so the error is CVODE's alone, of the order of its tolerance,
at any output step.
"""

from __future__ import annotations

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.master import Master, MasterSettings, monolithic
from cosim.schedule.replay import ScheduleUnit
from cosim.units import FmuModelExchangeUnit
from cosim.verification import linear

OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi, x10=1.0, x20=0.3)


def _run(algorithm: str, step: float, rtol: float = 1e-10, **kw):
    st = MasterSettings(algorithm=algorithm, step=step, stop_time=1.0, **kw)
    result = linear.simulate(OSC, st, rtol=rtol)
    assert result.status == "ok", result.message
    return result


def test_monolithic_oscillator_error_is_the_integrators_not_the_coupling():
    # 1 s, five periods of decay: CVODE at rtol = atol = 1e-10 keeps the global error near 1e-8
    coarse, fine = _run("monolithic", 0.01), _run("monolithic", 0.0025)
    e_coarse, e_fine = linear.error(OSC, coarse), linear.error(OSC, fine)
    assert e_coarse < 1e-7 and e_fine < 1e-7
    # no macro-step error: a 4x finer output grid changes the common samples by round-off only
    np.testing.assert_allclose(fine.outputs["a.y"][::4], coarse.outputs["a.y"], rtol=0, atol=1e-8)
    # the coupled Gauss-Seidel run at the same step is a thousand times less accurate
    gs = _run("gauss-seidel", 0.01)
    assert linear.error(OSC, gs) > 1e3 * e_coarse
    assert coarse.algorithm == "monolithic" and coarse.stats["macro_steps"] == 100
    assert (
        coarse.stats["integrator_steps"] > 0
        and coarse.stats["rhs_evaluations"] >= coarse.stats["integrator_steps"]
    )


def test_monolithic_error_follows_the_integrator_tolerance():
    errs = [linear.error(OSC, _run("monolithic", 0.01, rtol=r)) for r in (1e-5, 1e-7, 1e-9)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] < 1e-3  # a few hundred times rtol at most over the run


def test_auto_is_monolithic_for_model_exchange_units_and_records_what_ran():
    auto = _run("auto", 0.01)
    mono = _run("monolithic", 0.01)
    assert auto.algorithm == "monolithic"
    np.testing.assert_array_equal(auto.outputs["b.y"], mono.outputs["b.y"])


def test_auto_falls_back_to_gauss_seidel_when_a_unit_needs_co_simulation():
    st = MasterSettings(algorithm="auto", step=0.01, stop_time=1.0)
    us = linear.units(OSC)
    schedule = ScheduleUnit("drive", np.array([0.0, 1.0]), np.array([1.0]))
    assert monolithic.resolve(st, us, linear.CONNECTIONS) == "monolithic"
    assert monolithic.resolve(st, [*us, schedule], linear.CONNECTIONS) == "gauss-seidel"
    master = Master([*us, schedule], linear.CONNECTIONS, MasterSettings(algorithm="monolithic"))
    assert "ScheduleUnit" in monolithic.obstacle(master)
    radau = [FmuModelExchangeUnit(u.name, u.fmu_path, u.params, u.x0, integrator="radau") for u in us]
    assert monolithic.resolve(st, radau, linear.CONNECTIONS) == "gauss-seidel"  # the scene asked for Radau
    adaptive = MasterSettings(algorithm="auto", step=0.01, stop_time=1.0, adaptive=True)
    assert monolithic.resolve(adaptive, us, linear.CONNECTIONS) == "gauss-seidel"
    for u in [*us, *radau]:
        u.close()


def test_monolithic_with_an_adaptive_macro_step_is_a_one_line_error():
    with pytest.raises(CosimError, match="monolithic algorithm has no macro step"):
        MasterSettings(algorithm="monolithic", adaptive=True).check()


def test_monolithic_refuses_a_unit_without_a_right_hand_side():
    us = linear.units(OSC)
    schedule = ScheduleUnit("drive", np.array([0.0, 1.0]), np.array([1.0]))
    master = Master([*us, schedule], linear.CONNECTIONS, MasterSettings(algorithm="monolithic"))
    with pytest.raises(CosimError, match="cannot run: unit 'drive' is a ScheduleUnit"):
        master.run()
    master.close()


def test_independent_groups_are_separate_systems_with_the_same_result():
    # two copies of the oscillator that do not interact: two CVODE systems, each exactly the
    # system of one oscillator alone (so the same samples, bit for bit)
    from cosim_models import testsystems

    from cosim.master import Connection

    pa, pb = testsystems.oscillator_parameters(OSC.lam, OSC.omega)
    path = linear.fmu_path()
    copies = [
        FmuModelExchangeUnit(n, path, p, np.array([x0]), rtol=1e-10)
        for n, p, x0 in (("c", pa, OSC.x10), ("d", pb, OSC.x20))
    ]
    conns = [*linear.CONNECTIONS, Connection("c", "y", "d", "u"), Connection("d", "y", "c", "u")]
    st = MasterSettings(algorithm="monolithic", step=0.01, stop_time=1.0)
    master = Master([*linear.units(OSC), *copies], conns, st)
    assert sorted(sorted(u.name for u in g) for g in monolithic.components(master)) == [
        ["a", "b"],
        ["c", "d"],
    ]
    both = master.run()
    master.close()
    alone = _run("monolithic", 0.01)
    assert both.stats["monolithic_systems"] == 2
    np.testing.assert_array_equal(both.outputs["c.y"], alone.outputs["a.y"])
    np.testing.assert_array_equal(both.outputs["d.y"], alone.outputs["b.y"])
