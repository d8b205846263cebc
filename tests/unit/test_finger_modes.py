"""The finger's linearised modes (:func:`cosim.parts.finger.modes`) and their load-time step check
(:mod:`cosim.config.timescales`): closed form for one segment, CasADi's exact Jacobian for a chain."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from cosim_models import finger as finger_model

from cosim.config import timescales
from cosim.parts import finger as finger_part

ONE = {
    "segment_length": 0.02,
    "segment_mass": 0.01,
    "tip_mass": 0.03,
    "k_flex": 0.3,
    "k_lat": 0.9,
    "d_flex": 0.004,
    "d_lat": 0.007,
    "bend_per_pressure": 1e-5,
    **{f"base_{c}": 0.0 for c in "xyz"},
    "base_yaw": 0.0,
    **{f"gravity_{c}": 0.0 for c in "xyz"},
    "axis_local_x": 0.0,
    "axis_local_y": 0.0,
    "axis_local_z": -1.0,
}


def _roots(inertia: float, d: float, k: float) -> list[complex]:
    """Both roots of ``I λ² + d λ + k = 0`` [1/s]."""
    disc = np.sqrt(complex(d * d - 4 * inertia * k))
    return [(-d + disc) / (2 * inertia), (-d - disc) / (2 * inertia)]


def _sorted(lam: np.ndarray) -> np.ndarray:
    return np.array(sorted(lam, key=lambda v: (round(v.real, 6), v.imag)))


def test_one_segment_modes_are_the_joint_oscillators() -> None:
    """One segment, no gravity, straight at zero pressure: the mass ``m = m_seg + m_tip`` at the arm
    ``l`` swings about each joint axis with ``I = m l²``, so ``I λ² + d λ + k = 0`` per axis."""
    block = finger_model.block(ONE, 1)
    inertia = (ONE["segment_mass"] + ONE["tip_mass"]) * ONE["segment_length"] ** 2
    expected = _roots(inertia, ONE["d_flex"], ONE["k_flex"]) + _roots(inertia, ONE["d_lat"], ONE["k_lat"])
    got = finger_part.modes(block, 0.0)
    np.testing.assert_allclose(_sorted(got), _sorted(np.array(expected)), rtol=1e-6)


def test_chain_modes_match_the_exact_jacobian() -> None:
    """Eight segments under gravity at a pressurised, bent state: the finite-difference eigenvalues
    against those of CasADi's algorithmic Jacobian of the reference (M⁻¹ b) formulation."""
    values = dict(ONE, segment_length=0.011875, segment_mass=0.0025, tip_mass=0.052, gravity_z=-9.80665)
    n, pressure = 8, 1e4
    block = finger_model.block(values, n)
    q0 = np.concatenate([np.full(n, 0.1), np.full(n, 0.01), np.zeros(2 * n)])
    block = dataclasses.replace(block, x0=tuple(q0))
    x = ca.MX.sym("x", 4 * n)
    u = ca.DM([pressure, *finger_part.PRESSURE_ONLY])
    xdot, _ = finger_model.reference_function(n)(x, u, ca.DM(block.p0))
    exact = np.linalg.eigvals(ca.Function("J", [x], [ca.jacobian(xdot, x)])(q0).full())
    got = finger_part.modes(block, pressure)
    np.testing.assert_allclose(_sorted(got), _sorted(exact), rtol=1e-5, atol=1e-6 * np.abs(exact).max())


def test_fastest_oscillatory_mode_is_checked_only_when_coupled() -> None:
    """The finger's time scale is ``1/|λ|`` of its fastest complex pair (the real modes are not
    coupled scales), listed only when a connection feeds the finger; a step beyond 2 τ is refused."""
    block = finger_model.block(ONE, 1)
    parts = {"finger": {"type": "finger", "pressure": 0.0}}
    assert timescales.coupled(parts, [], {}, {"finger": block}) == []
    fed = [("magnetics", "coil_force", "finger", "force")]
    scales = timescales.coupled(parts, fed, {}, {"finger": block})
    inertia = (ONE["segment_mass"] + ONE["tip_mass"]) * ONE["segment_length"] ** 2
    tau = 1 / np.sqrt(ONE["k_lat"] / inertia)  # |λ| of a complex pair is the undamped frequency
    assert [s.seconds for s in scales] == pytest.approx([tau], rel=1e-6)
    assert timescales.check_step(1.9 * tau, scales) == ""
    reason = timescales.check_step(2.1 * tau, scales)
    assert "oscillatory mode of finger parts.finger" in reason


def test_overdamped_finger_has_no_coupled_scale() -> None:
    """Damping beyond critical on both axes: all four modes are real decays, no time scale."""
    inertia = (ONE["segment_mass"] + ONE["tip_mass"]) * ONE["segment_length"] ** 2
    values = dict(ONE, d_flex=3 * np.sqrt(ONE["k_flex"] * inertia), d_lat=3 * np.sqrt(ONE["k_lat"] * inertia))
    block = finger_model.block(values, 1)
    assert np.all(np.abs(finger_part.modes(block, 0.0).imag) == 0)
    parts = {"finger": {"type": "finger", "pressure": 0.0}}
    assert timescales.coupled(parts, [("m", "f", "finger", "force")], {}, {"finger": block}) == []
