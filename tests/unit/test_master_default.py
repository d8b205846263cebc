"""The default extrapolation of the co-simulation algorithms (docs/numerics.md, "The default extrapolation").

A run that leaves ``extrapolation`` out gets :data:`cosim.master.settings.DEFAULT_EXTRAPOLATION`
(2) when some unit is coupled and the coupling is explicit (Jacobi, Gauss-Seidel), 0 otherwise
(iterated couplings, monolithic, nothing coupled); the order that ran is in the result and the
dataset.  Where a unit cannot roll back, the start-up of the extrapolation
steps at the order its communication points allow instead of iterating.  The references: the
analytic solution of the split oscillator (cosim.verification.linear) and the monolithic run of
the guidance scene.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cosim
from cosim.master import MasterSettings, Result, global_tolerance
from cosim.master.settings import DEFAULT_EXTRAPOLATION
from cosim.verification import linear

OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi)
T = 0.5
GUIDANCE = Path(__file__).resolve().parents[2] / "models" / "scenes" / "guidance.toml"


def _run(settings: MasterSettings, rollback: bool = True) -> Result:
    units = linear.units(OSC)
    for u in units:
        if not rollback:
            u.can_rollback = False  # as if the units were FMUs without canGetAndSetFMUstate
    try:
        return global_tolerance.run(units, linear.CONNECTIONS, settings)
    finally:
        for u in units:
            u.close()


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_the_default_is_extrapolation_2_and_closer_to_the_exact_solution_than_hold(algorithm):
    assert DEFAULT_EXTRAPOLATION == 2
    st = MasterSettings(algorithm=algorithm, step=0.01, stop_time=T)
    default = _run(st)
    assert default.status == "ok" and default.extrapolation == 2
    two = _run(MasterSettings(algorithm=algorithm, step=0.01, stop_time=T, extrapolation=2))
    hold = _run(MasterSettings(algorithm=algorithm, step=0.01, stop_time=T, extrapolation=0))
    assert hold.extrapolation == 0
    np.testing.assert_array_equal(default.outputs["a.y"], two.outputs["a.y"])  # the same run
    e_default, e_hold = linear.error(OSC, default), linear.error(OSC, hold)
    # hold is first order (error ~ h), extrapolation 2 third order (~ h^3): 30x at h = 0.01 at least
    assert e_default < e_hold / 30, (e_default, e_hold)


@pytest.mark.parametrize("algorithm", ["newton", "gauss-seidel-iterated"])
def test_the_iterated_couplings_hold_by_default(algorithm):
    # with order 2 Newton is unstable on the stress suite's stiff oscillator (amplitude 354 where
    # the exact one decays from 1); the iterated couplings keep the hold unless asked
    st = MasterSettings(algorithm=algorithm, step=0.01, stop_time=0.1)
    default = _run(st)
    hold = _run(MasterSettings(algorithm=algorithm, step=0.01, stop_time=0.1, extrapolation=0))
    assert default.status == "ok" and default.extrapolation == 0
    np.testing.assert_array_equal(default.outputs["b.y"], hold.outputs["b.y"])


def test_nothing_coupled_or_monolithic_runs_without_extrapolation():
    mono = _run(MasterSettings(algorithm="monolithic", step=0.01, stop_time=0.1))
    assert mono.status == "ok" and mono.extrapolation == 0
    lone = linear.units(OSC)[:1]  # unit a alone: its input is not connected
    try:
        r = global_tolerance.run(lone, [], MasterSettings(algorithm="jacobi", step=0.01, stop_time=0.1))
    finally:
        lone[0].close()
    assert r.status == "ok" and r.extrapolation == 0


def test_without_rollback_the_start_up_steps_at_lower_order_and_never_repeats_a_step():
    steps = (0.01, 0.005)
    errors = {}
    for rollback in (True, False):
        out = []
        for h in steps:
            r = _run(MasterSettings(algorithm="gauss-seidel", step=h, stop_time=T), rollback)
            assert r.status == "ok" and r.extrapolation == 2, r.message
            n = round(T / h)
            if not rollback:  # one sweep a step: no start-up iteration (it would need a rollback)
                assert r.stats["coupling_sweeps"] == n and r.stats["coupling_iterations"] == 0
            else:  # the two start-up steps iterate (rolled back at least once each)
                assert r.stats["coupling_sweeps"] > n
            out.append(linear.error(OSC, r))
        errors[rollback] = np.array(out)
    order = {k: float(np.log(e[0] / e[1]) / np.log(2)) for k, e in errors.items()}
    # iterated start-up: third order; explicit start-up: its first (held) step's error O(h^2)
    # persists, so second order, but still far below the hold's first-order error
    assert 2.6 < order[True] < 3.4, order
    assert 1.7 < order[False] < 2.4, order
    hold = linear.error(
        OSC, _run(MasterSettings(algorithm="gauss-seidel", step=0.01, stop_time=T, extrapolation=0))
    )
    assert errors[False][0] < hold / 10, (errors, hold)


def test_the_default_guidance_co_simulation_is_closer_to_the_monolithic_run_than_hold():
    stop = 0.15  # through the contact (about 104 ms)
    mono = cosim.run(GUIDANCE, stop_time=stop)
    default = cosim.run(GUIDANCE, algorithm="gauss-seidel", stop_time=stop)
    hold = cosim.run(GUIDANCE, algorithm="gauss-seidel", stop_time=stop, extrapolation=0)
    assert default.attrs["extrapolation"] == 2 and default.attrs["extrapolation_requested"] == "default"
    assert hold.attrs["extrapolation"] == 0 and hold.attrs["extrapolation_requested"] == "0"
    assert mono.attrs["algorithm"] == "monolithic" and mono.attrs["extrapolation"] == 0
    ref = mono["finger__tip_position"].values  # (time, 3) [m]
    travel = float(np.max(np.linalg.norm(ref - ref[0], axis=1)))  # the tip's largest displacement

    def err(ds):
        return float(np.max(np.linalg.norm(ds["finger__tip_position"].values - ref, axis=1))) / travel

    e_default, e_hold = err(default), err(hold)
    assert e_default < e_hold / 3, (e_default, e_hold)
