"""The held object's physics (models/held_object.py) against closed forms: the normal contact
law, the regularised Coulomb friction, Newton's third law over the fingertips, the palm plane,
the pulse's impulse and free fall under gravity."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from cosim_models import STANDARD_GRAVITY
from cosim_models import held_object as model

from cosim.parts.held_object import NEUTRAL

CONTACT = {
    "radius": 0.04,
    "tip_radius": 0.005,
    "contact_stiffness": 1000.0,
    "contact_damping": 2.0,
    "friction": 0.8,
    "friction_speed": 1e-3,
}
BODY = {
    **NEUTRAL,
    "mass": 0.03,
    "magnet_offset_z": 0.03,
}


NO_LOAD = [0.0] * 6
"""A fingertip's other load (force, torque): none."""


def _contacts(u: list[float], palm: tuple[list[float], list[float]] | None = None, n: int = 1) -> np.ndarray:
    f = model.contact_function(CONTACT, n, palm)
    return np.asarray(f(ca.DM(u))).reshape(-1)


def test_normal_force_is_stiffness_times_penetration_along_the_centre_line() -> None:
    depth = 1e-4  # [m]
    d = np.array([3.0, 0.0, 4.0]) / 5.0 * (0.045 - depth)  # object centre minus tip, 0.1 mm deep
    y = _contacts([*d, 0, 0, 0, 0, 0, 0, 0, 0, 0, *NO_LOAD])
    force, tip_force, normal = y[0:3], y[3:6], y[9]
    assert normal == pytest.approx(1000.0 * depth, rel=1e-12)
    np.testing.assert_allclose(force, normal * np.array([0.6, 0.0, 0.8]), rtol=1e-12)
    np.testing.assert_allclose(tip_force, -force, rtol=0, atol=0)  # Newton's third law, exactly
    np.testing.assert_array_equal(y[6:9], np.zeros(3))  # no torque: a point contact
    apart = _contacts([0, 0, 0.046, 0, 0, 0, 0, 0, 0, 0, 0, 0, *NO_LOAD])  # 1 mm apart: no force
    np.testing.assert_array_equal(apart, np.zeros(apart.size))


def test_friction_is_regularised_coulomb_against_the_sliding_velocity() -> None:
    depth, slide = 2e-4, 3e-3  # [m], [m/s] along x, tangential to the z normal
    y = _contacts([0, 0, 0.045 - depth, slide, 0, 0, 0, 0, 0, 0, 0, 0, *NO_LOAD])
    fn = 1000.0 * depth
    expected = -0.8 * fn * slide / math.sqrt(slide**2 + 1e-6)
    assert y[0] == pytest.approx(expected, rel=1e-12)  # 95 % of mu F_n at 3 v_s
    assert y[2] == pytest.approx(fn, rel=1e-12)
    assert abs(y[0]) < 0.8 * fn  # never more than Coulomb's bound


def test_three_fingertips_and_the_palm_balance() -> None:
    r = np.array([0.0, 0.0, -0.04])
    tips = [np.array([0.0, 0.03, -0.07]), np.array([0.0, -0.03, -0.07]), np.array([0.02, 0.0, -0.08])]
    u = [*r, 0.0, 0.0, 0.0]
    for tip in tips:
        u += [*tip, 0.01, -0.02, 0.005, *NO_LOAD]  # moving fingertips: damping and friction act
    palm = ([0.0, 0.0, 0.0], [0.0, 0.0, -1.0])
    y_without = _contacts(u, None, 3)
    y = _contacts([*u[:2], -0.0399, *u[3:]], palm, 3)  # 0.1 mm into the palm
    on_tips = sum(y[3 + 6 * k : 6 + 6 * k] for k in range(3))
    palm_force = y[-1]
    assert palm_force == pytest.approx(1000.0 * 1e-4, rel=1e-9)  # at rest: k x depth
    np.testing.assert_allclose(y[0:3] + on_tips, [0.0, 0.0, -palm_force], atol=1e-15)
    assert y_without[-1] == 0.0


def test_a_fingertip_load_is_added_to_the_contact_reaction() -> None:
    """A coil on the fingertip: the finger's one force input gets the magnetic force plus the
    contact reaction, its torque input the magnetic torque."""
    load, torque = [0.1, -0.2, 0.3], [1e-3, 2e-3, -3e-3]
    u = [0, 0, 0.0449, 0, 0, 0, 0, 0, 0, 0, 0, 0]  # 0.1 mm deep, straight above the tip
    plain = _contacts([*u, *NO_LOAD])
    loaded = _contacts([*u, *load, *torque])
    np.testing.assert_array_equal(loaded[0:3], plain[0:3])  # the object does not feel it
    np.testing.assert_allclose(loaded[3:6], plain[3:6] + np.array(load), rtol=0, atol=1e-18)
    np.testing.assert_array_equal(loaded[6:9], torque)


def _integrate(values: dict[str, float], t: float, x0: tuple[float, ...], u: list[float]) -> np.ndarray:
    blk = model.block(values, x0[:3])  # type: ignore[arg-type]
    x = ca.SX.sym("x", 7)
    ode = {"x": x, "ode": blk.function(x, ca.DM(u), ca.DM(blk.p0))[0]}
    sim = ca.integrator("s", "cvodes", ode, 0.0, t, {"abstol": 1e-12, "reltol": 1e-12})
    return np.asarray(sim(x0=ca.DM(blk.x0))["xf"]).reshape(-1)


def test_free_fall_and_the_pulse_impulse() -> None:
    t = 0.1
    x = _integrate(BODY, t, (0.0, 0.0, 0.0), [0.0] * 6)
    assert x[2] == pytest.approx(-0.5 * STANDARD_GRAVITY * t**2, rel=1e-9)
    assert x[5] == pytest.approx(-STANDARD_GRAVITY * t, rel=1e-9)
    assert x[6] == pytest.approx(t, rel=1e-12)  # the pulse clock is the time
    # no gravity: a 0.5 N, 20 ms pulse along +y gives the momentum A T (smooth edges: tanh)
    pulse = {
        **BODY,
        "gravity_z": 0.0,
        "pulse_amplitude": 0.5,
        "pulse_direction_z": 0.0,
        "pulse_direction_y": 1.0,
    }
    pulse |= {"pulse_start": 0.02, "pulse_duration": 0.02}
    x = _integrate(pulse, t, (0.0, 0.0, 0.0), [0.0] * 6)
    assert 0.03 * x[4] == pytest.approx(0.5 * 0.02, rel=1e-6)
    # the external and contact inputs add: 0.1 N up from each cancels the 30 g weight to 2 %
    x = _integrate(BODY, t, (0.0, 0.0, 0.0), [0.0, 0.0, 0.1, 0.0, 0.0, 0.1942])
    assert x[5] == pytest.approx((0.2942 / 0.03 - STANDARD_GRAVITY) * t, rel=1e-9)
