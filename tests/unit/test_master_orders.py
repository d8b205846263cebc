"""Convergence orders of the coupling algorithms on the split oscillator (analytic solution).

Units a and b are first-order model-exchange FMUs (cosim_models.testsystems.first_order,
built by CasADi) integrated by CVODE at rtol 1e-10, coupled a.y -> b.u, b.y -> a.u:
x' = [[-λ, ω], [-ω, -λ]] x with the exact solution e^{-λt} (rotation by ωt) x(0)
(cosim_models.testsystems.oscillator_solution).  The only error is the coupling error.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.master import MasterSettings
from cosim.verification import linear

OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi)
STEPS = (0.01, 0.005, 0.0025)
T = 1.0


def _errors(algorithm: str, k: int, **kw) -> np.ndarray:
    out = []
    for h in STEPS:
        r = linear.simulate(
            OSC, MasterSettings(algorithm=algorithm, step=h, stop_time=T, extrapolation=k, **kw)
        )
        assert r.status == "ok", r.message
        out.append(linear.error(OSC, r))
    return np.array(out)


def _order(errors: np.ndarray) -> float:
    return float(np.polyfit(np.log(STEPS), np.log(errors), 1)[0])


@pytest.fixture(scope="module")
def explicit_errors() -> dict[tuple[str, int], np.ndarray]:
    return {(a, k): _errors(a, k) for a in ("jacobi", "gauss-seidel") for k in (0, 1, 2)}


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
@pytest.mark.parametrize("k", [0, 1, 2])
def test_observed_order_is_extrapolation_order_plus_one(explicit_errors, algorithm, k):
    assert abs(_order(explicit_errors[(algorithm, k)]) - (k + 1)) <= 0.3


@pytest.mark.parametrize("k", [0, 1, 2])
def test_gauss_seidel_is_at_least_as_accurate_as_jacobi(explicit_errors, k):
    assert np.all(explicit_errors[("gauss-seidel", k)] <= explicit_errors[("jacobi", k)] * (1 + 1e-9))


def test_iterated_coupling_converges_to_the_same_solution_with_fixed_point_and_newton():
    runs = {}
    for alg in ("jacobi-iterated", "gauss-seidel-iterated", "newton"):
        runs[alg] = linear.simulate(
            OSC,
            MasterSettings(
                algorithm=alg, step=0.005, stop_time=0.5, extrapolation=1, coupling_tolerance=1e-10
            ),
        )
        assert runs[alg].status == "ok" and runs[alg].stats["coupling_not_converged"] == 0
    ya = {a: r.outputs["a.y"][:, 0] for a, r in runs.items()}
    # the same implicit (interpolated) coupling: the fixed points agree to the coupling tolerance
    assert np.max(np.abs(ya["newton"] - ya["jacobi-iterated"])) < 1e-8
    assert np.max(np.abs(ya["newton"] - ya["gauss-seidel-iterated"])) < 1e-8
    # Newton with the exact step-map Jacobian of a linear system: about one update per step
    n = runs["newton"].stats
    assert n["coupling_iterations"] <= 1.3 * n["macro_steps"]
    assert n["coupling_iterations"] < runs["jacobi-iterated"].stats["coupling_iterations"] / 2
    assert n["directional_derivatives"] > 0 and n["jacobian_updates"] >= 1


def test_iterated_coupling_with_quadratic_interpolation_is_third_order():
    errs = _errors("newton", 2, coupling_tolerance=1e-11)
    assert abs(_order(errs) - 3) <= 0.3


def test_non_convergence_is_reported_not_silent():
    r = linear.simulate(
        OSC,
        MasterSettings(
            algorithm="jacobi-iterated", step=0.01, stop_time=0.1, coupling_tolerance=1e-14, max_iterations=2
        ),
    )
    assert r.status == "ok"
    assert r.stats["coupling_not_converged"] == r.stats["macro_steps"] == 10
    assert "did not converge in 2 iterations" in r.message and r.events[
        "coupling_not_converged"
    ] == pytest.approx(0.01)
    assert r.stats["max_coupling_residual"] > 1e-14


def test_adaptive_step_meets_the_tolerance_within_its_bounds():
    tol = 1e-5
    st = MasterSettings(
        algorithm="gauss-seidel",
        step=0.05,
        stop_time=1.0,
        extrapolation=1,
        adaptive=True,
        tolerance=tol,
        step_min=0.05 / 64,
    )
    r = linear.simulate(OSC, st)
    assert r.status == "ok" and r.stats["rejected_steps"] >= 1  # the first step of 50 ms is too large
    assert st.step_min - 1e-15 <= r.stats["smallest_step"] and r.stats["largest_step"] <= st.step + 1e-15
    assert r.stats["max_error_estimate"] <= tol and r.stats["tolerance_not_met"] == 0
    # output on the grid t0 + k * step
    np.testing.assert_array_equal(r.time, 0.05 * np.arange(21))
    # the system is contractive (|e^{Mt}| = e^{-λt} <= 1), so the global error is at most the sum of
    # the local errors, each below its step-doubling estimate, and that is at most N * tol
    err = linear.error(OSC, r)
    assert err <= r.stats["sum_error_estimate"] <= r.stats["macro_steps"] * tol


def test_global_tolerance_control_meets_the_tolerance_where_local_control_does_not():
    # a growing oscillation (λ = -1: |x| grows as e^t) adds up and amplifies the local errors; the
    # error is normalised by the largest |x| of the exact solution, as the error measure of cosim accuracy
    osc = linear.Oscillator(lam=-1.0, omega=2 * np.pi)
    tol = 1e-3
    kw = dict(algorithm="gauss-seidel", step=0.05, stop_time=2.0, extrapolation=1, adaptive=True)
    kw.update(tolerance=tol, step_min=0.05 / 256)
    scale = float(np.max(np.abs(osc.solution(0.05 * np.arange(41)))))
    local = linear.simulate(osc, MasterSettings(**kw))
    assert local.status == "ok" and "passes" not in local.stats
    assert linear.error(osc, local) / scale > 3 * tol  # measured 12 tol: the tolerance is per step
    r = linear.simulate(osc, MasterSettings(**kw, tolerance_control="global"))
    assert r.status == "ok" and r.stats["global_tolerance_met"] == 1, r.message
    err = linear.error(osc, r) / scale
    # the estimate (the last two passes' difference, times rho/(1-rho) >= 1) bounds the actual error
    assert err <= r.stats["global_error_estimate"] <= tol
    tols = json.loads(r.stats["pass_tolerances"])
    caps = json.loads(r.stats["pass_step_max"])
    assert r.stats["passes"] == len(tols) >= 2 and tols[0] == tol
    np.testing.assert_allclose(tols, tol * 0.1 ** np.arange(len(tols)))  # each pass 10x tighter
    np.testing.assert_allclose(caps, 0.05 / 2.0 ** np.arange(len(caps)))  # and its largest step halved
    assert r.stats["largest_step"] <= caps[-1] * (1 + 1e-12)
    np.testing.assert_array_equal(r.time, 0.05 * np.arange(41))  # the output grid is the user's
    assert r.wall_time >= sum(json.loads(r.stats["pass_wall_times"])) * (1 - 1e-9)


def test_step_max_bounds_the_adaptive_step_and_bad_settings_are_refused():
    st = MasterSettings(step=0.05, stop_time=0.5, extrapolation=1, adaptive=True, tolerance=1e-3)
    st.step_max = 0.01  # rounded down to 0.05 / 8
    r = linear.simulate(OSC, st)
    assert r.status == "ok" and r.stats["largest_step"] <= 0.05 / 8 * (1 + 1e-12)
    assert r.stats["macro_steps"] >= 0.5 / (0.05 / 8) - 1e-9
    for bad, match in (
        ({"tolerance_control": "global", "adaptive": False}, "needs adaptive"),
        ({"tolerance_control": "sometimes"}, "unknown tolerance_control"),
        ({"step_max": 0.1}, "step_max must be"),
        ({"max_passes": 1}, "max_passes"),
    ):
        s = MasterSettings(step=0.05, stop_time=0.5, adaptive=True)
        for key, value in bad.items():
            setattr(s, key, value)
        with pytest.raises(CosimError, match=match):
            s.check()
