"""Finger statics against beam-like hand solutions (CasADi functions, no FMU)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from cosim_models import finger as finger_model

from cosim.parts.finger import equilibrium as finger_equilibrium


def _p_dict(values: dict[str, float]) -> dict[str, float]:
    return {var.name: float(values[var.name]) for var in finger_model.PARAMS}


def _solve_static(
    n: int, values: dict[str, float], u: list[float], q_guess: np.ndarray | None = None
) -> np.ndarray:
    """q with static_function(q, u, p) = 0, by CasADi's Newton rootfinder."""
    static = finger_model.static_function(n)
    q = ca.SX.sym("q", 2 * n)
    p = ca.DM([values[var.name] for var in finger_model.PARAMS])
    residual = ca.Function("r", [q], [static(q, ca.DM(u), p)])
    solver = ca.rootfinder(
        "static", "newton", residual, {"abstol": 1e-15, "max_iter": 50, "error_on_fail": True}
    )
    q0 = np.zeros(2 * n) if q_guess is None else q_guess
    sol = np.asarray(solver(ca.DM(q0)).full()).reshape(-1)
    res = np.asarray(residual(ca.DM(sol)).full()).reshape(-1)
    assert np.max(np.abs(res)) < 1e-12
    return sol


def _tip(n: int, values: dict[str, float], q: np.ndarray) -> np.ndarray:
    nodes, _, _ = finger_model.kinematics(ca.DM(q), _p_dict(values), n)
    return np.asarray(ca.DM(nodes[n]).full()).reshape(-1)


@pytest.fixture
def weightless(make_finger_values):  # type: ignore[no-untyped-def]
    return make_finger_values(gravity=(0.0, 0.0, 0.0))


def _small_deflection(n: int, length: float, stiffness: float, force: float) -> float:
    """δ = Σ_j lever_j² F / k, lever_j = (n - j) l the distance from joint j to the tip."""
    levers = length * np.arange(n, 0, -1)
    return float(np.sum(levers**2) * force / stiffness)


def test_straight_finger_geometry(weightless, finger_segments) -> None:  # type: ignore[no-untyped-def]
    n = finger_segments
    tip = _tip(n, weightless, np.zeros(2 * n))
    np.testing.assert_allclose(tip, [n * weightless["segment_length"], 0.0, 0.0], rtol=1e-15, atol=1e-18)
    # unloaded, weightless, unpressurised: the straight finger is the equilibrium
    static = finger_model.static_function(n)
    p = ca.DM([weightless[var.name] for var in finger_model.PARAMS])
    res = np.asarray(static(ca.DM.zeros(2 * n), ca.DM.zeros(7), p).full())
    np.testing.assert_array_equal(res, 0.0)


@pytest.mark.parametrize("force", [1e-3, -1e-3])
def test_flexion_tip_deflection_under_small_tip_force(weightless, finger_segments, force: float) -> None:  # type: ignore[no-untyped-def]
    n = finger_segments
    q = _solve_static(n, weightless, [0.0, 0.0, 0.0, force, 0.0, 0.0, 0.0])
    tip = _tip(n, weightless, q)
    expected = _small_deflection(n, weightless["segment_length"], weightless["k_flex"], force)
    assert tip[2] == pytest.approx(expected, rel=1e-2)
    assert np.abs(tip[1]) < 1e-15  # an in-plane load leaves the lateral joints alone
    np.testing.assert_array_equal(q[n:], 0.0)
    # a force along +z lifts the tip: the flexion angles (which curl towards -z) are negative
    assert np.all(np.sign(q[:n]) == -np.sign(force))


@pytest.mark.parametrize("force", [1e-3, -2e-3])
def test_lateral_tip_deflection_under_small_tip_force(weightless, finger_segments, force: float) -> None:  # type: ignore[no-untyped-def]
    n = finger_segments
    q = _solve_static(n, weightless, [0.0, 0.0, force, 0.0, 0.0, 0.0, 0.0])
    tip = _tip(n, weightless, q)
    expected = _small_deflection(n, weightless["segment_length"], weightless["k_lat"], force)
    assert tip[1] == pytest.approx(expected, rel=1e-2)
    assert np.abs(tip[2]) < 1e-15
    np.testing.assert_array_equal(q[:n], 0.0)


def test_lateral_deflection_with_rotated_offset_base(make_finger_values, finger_segments) -> None:  # type: ignore[no-untyped-def]
    """The same lateral load expressed in the frame of a yawed, offset base."""
    n = finger_segments
    yaw = 0.6
    base = np.array([0.01, -0.02, 0.03])
    values = make_finger_values(base=tuple(base), base_yaw=yaw, gravity=(0.0, 0.0, 0.0))
    lateral = np.array([-np.sin(yaw), np.cos(yaw), 0.0])  # the base's local y axis in world
    force = 1e-3
    q = _solve_static(n, values, [0.0, *(force * lateral), 0.0, 0.0, 0.0])
    tip = _tip(n, values, q) - base
    expected = _small_deflection(n, values["segment_length"], values["k_lat"], force)
    assert float(tip @ lateral) == pytest.approx(expected, rel=1e-2)


def test_tip_torque_bends_every_joint_equally(weightless, finger_segments) -> None:  # type: ignore[no-untyped-def]
    """A torque τ_y about the world y axis loads every flexion joint with τ_y: θ_j = τ_y / k."""
    n = finger_segments
    tau = 0.02
    q = _solve_static(n, weightless, [0.0, 0.0, 0.0, 0.0, 0.0, tau, 0.0])
    np.testing.assert_allclose(q[:n], tau / weightless["k_flex"], rtol=1e-12)
    np.testing.assert_array_equal(q[n:], 0.0)


@pytest.mark.parametrize("pressure", [0.0, 5e3, 20e3])
def test_pressure_moves_the_rest_angles_only(weightless, finger_segments, pressure: float) -> None:  # type: ignore[no-untyped-def]
    """Weightless and unloaded, the equilibrium is θ_j = c_p p, ψ_j = 0 exactly."""
    n = finger_segments
    block = finger_model.block(weightless, n)
    x = finger_equilibrium(block, n, pressure)
    q_rest = weightless["bend_per_pressure"] * pressure
    np.testing.assert_allclose(x[:n], q_rest, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(x[n:], 0.0, atol=1e-15)


def test_gravity_sag_is_downwards_and_linear_for_a_light_finger(make_finger_values, finger_segments) -> None:  # type: ignore[no-untyped-def]
    """Small-deflection superposition of the node weights: joint j carries the moment
    M_j = Σ_{i>j} m_i g (x_i - x_j), bends by M_j / k and lowers the tip by (M_j / k) lever_j."""
    n = finger_segments
    g = 1e-3  # a tiny gravity keeps the response linear
    values = make_finger_values(gravity=(0.0, 0.0, -g))
    q = _solve_static(n, values, [0.0] * 7)
    tip = _tip(n, values, q)
    seg, k = values["segment_length"], values["k_flex"]
    # joint j (0-based, at node j) carries the moment of the weights of nodes j+1..n
    masses = np.full(n, values["segment_mass"])
    masses[-1] += values["tip_mass"]
    moments = np.array([sum(masses[i] * g * (i + 1 - j) * seg for i in range(j, n)) for j in range(n)])
    theta = moments / k  # positive: curls towards -z
    expected = -float(sum(theta[j] * (n - j) * seg for j in range(n)))
    assert tip[2] < 0.0
    assert tip[2] == pytest.approx(expected, rel=1e-2)
