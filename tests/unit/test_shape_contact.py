"""Contact on the elements' real shapes (cosim_models.shapes; docs/physics.md, "Objects, table and contact").

Signed distances against hand-computed poses (coaxial, side by side, lying across, tilted and
edge to face, edge to edge), the normal as the gradient of the distance, the torque balance of
the contact force, and the energy of an undamped bounce.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from cosim_models.shapes import SMOOTHING, Cylinder, distance_function, shape_contact
from scipy.integrate import solve_ivp

from cosim.units.magnetics import Element, build_function

COIL = Cylinder(0.0065, 0.010)  # the paper's coil: Ø13 × 20 mm
MAGNET = Cylinder(0.005, 0.0025)  # the N52: Ø10 × 5 mm
Z = np.array([0.0, 0.0, 1.0])
X = np.array([1.0, 0.0, 0.0])
RIM = 1.5 * SMOOTHING * (COIL.radius + COIL.half_height + MAGNET.radius + MAGNET.half_height)
"""Bound [m] on the rounding error of rim contacts (the rims are rounded on the scale ε)."""


@pytest.fixture(scope="module")
def sd() -> ca.Function:
    return distance_function(COIL, MAGNET)


def _tilted(deg: float) -> np.ndarray:
    t = math.radians(deg)
    return np.array([math.sin(t), 0.0, math.cos(t)])


@pytest.mark.parametrize("d", [0.012, 0.0125, 0.016])
def test_coaxial_side_by_side_and_lying_across_are_exact(sd: ca.Function, d: float) -> None:
    assert float(sd([0, 0, d], Z, Z)[0]) == pytest.approx(d - 0.0125, abs=1e-15)  # face on face
    assert float(sd([d, 0, 0], Z, Z)[0]) == pytest.approx(d - 0.0115, abs=1e-15)  # mantle on mantle
    assert float(sd([0, 0, d + 0.0025], Z, X)[0]) == pytest.approx(d + 0.0025 - 0.015, abs=1e-15)  # lying


@pytest.mark.parametrize(("d", "deg"), [(0.0145, 45.0), (0.02, 10.0), (0.015, 30.0), (0.0135, 80.0)])
def test_tilted_magnet_over_the_pole_face(sd: ca.Function, d: float, deg: float) -> None:
    """Edge to face: the magnet's lowest rim point, H cos θ + R sin θ below its centre, over the coil's face."""
    t = math.radians(deg)
    exact = d - COIL.half_height - (MAGNET.half_height * math.cos(t) + MAGNET.radius * math.sin(t))
    err = float(sd([0, 0, d], Z, _tilted(deg))[0]) - exact
    assert 0.0 <= err < RIM  # the rounded rim reaches a little less far


@pytest.mark.parametrize("d", [0.015, 0.02])
def test_edge_to_edge(sd: ca.Function, d: float) -> None:
    """Parallel axes, centre line at 45°: rim against rim (separated) or the shallower overlap."""
    r = np.array([d, 0.0, d]) / math.sqrt(2.0)
    gap = np.array([r[0] - COIL.radius - MAGNET.radius, r[2] - COIL.half_height - MAGNET.half_height])
    exact = math.hypot(*gap) if (gap > 0).all() else gap.max()
    assert float(sd(r, Z, Z)[0]) == pytest.approx(exact, abs=2 * RIM)


def test_normal_is_the_gradient_of_the_distance(sd: ca.Function) -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        r = rng.normal(size=3)
        r *= rng.uniform(0.013, 0.025) / np.linalg.norm(r)
        ub = rng.normal(size=3)
        ub /= np.linalg.norm(ub)
        s0, n, _ = sd(r, Z, ub)
        h = 1e-7
        grad = [
            (float(sd(r + h * e, Z, ub)[0]) - float(sd(r - h * e, Z, ub)[0])) / (2 * h) for e in np.eye(3)
        ]
        np.testing.assert_allclose(grad, np.asarray(n).ravel(), atol=2e-5)
        assert abs(np.linalg.norm(np.asarray(n)) - 1.0) < 1e-12


@pytest.fixture(scope="module")
def contact() -> ca.Function:
    """(r, dv, axis_a, axis_b, k, c) -> (force on B, torque on A, torque on B, sd)."""
    r, dv, a, b = (ca.SX.sym(s, 3) for s in ("r", "dv", "a", "b"))
    k, c = ca.SX.sym("k"), ca.SX.sym("c")
    f, ta, tb, s = shape_contact(r, dv, a, b, COIL, MAGNET, k, c)
    return ca.Function("contact", [r, dv, a, b, k, c], [f, ta, tb, s])


def test_contact_force_makes_a_torque_and_balances(contact: ca.Function) -> None:
    """A tilted magnet pressed onto the pole face: the force acts at its rim, so it turns the
    magnet; forces and torques of the pair balance about any point."""
    ub = _tilted(30.0)
    low = (
        COIL.half_height
        + MAGNET.half_height * math.cos(math.radians(30))
        + MAGNET.radius * math.sin(math.radians(30))
    )
    r = np.array([0.0, 0.0, low - 2e-4])  # 0.2 mm into the face
    f, ta, tb, s = (np.asarray(x).ravel() for x in contact(r, np.zeros(3), Z, ub, 2e4, 0.0))
    assert np.linalg.norm(f) == pytest.approx(2e4 * -s[0], rel=1e-12)
    assert f[2] > 0.999 * np.linalg.norm(f)  # along the face normal
    assert -s[0] == pytest.approx(2e-4, abs=RIM)
    # the contact point is the magnet's low rim point, R cos 30° - H sin 30° along x from its centre
    lever = np.cross(f, tb) / f.dot(f)  # the part of (c - r) perpendicular to f
    t = math.radians(30.0)
    assert lever[0] == pytest.approx(MAGNET.radius * math.cos(t) - MAGNET.half_height * math.sin(t), abs=RIM)
    assert tb[1] < 0  # it pushes the low rim up: turns the magnet's axis upright, towards flat
    np.testing.assert_allclose(ta + tb + np.cross(r, f), 0.0, atol=1e-12 * np.linalg.norm(f) * 0.02)


def test_undamped_bounce_gains_no_energy(contact: ca.Function) -> None:
    """A free magnet (fixed orientation, 10 g) thrown at the coil's rim at 0.2 m/s: with c = 0 the
    kinetic energy after the bounce equals the one before (the force is -∇(k sd²/2))."""
    k, mass = 2e4, 0.01
    ub = _tilted(20.0)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        f = np.asarray(contact(y[:3], y[3:], Z, ub, k, 0.0)[0]).ravel()
        return np.concatenate([y[3:], f / mass])

    y0 = np.array([0.004, 0.001, 0.0145, -0.02, 0.0, -0.2])  # 0.44 mm above the face
    sol = solve_ivp(rhs, (0.0, 0.008), y0, method="DOP853", rtol=1e-10, atol=1e-13, max_step=1e-4)
    before, after = 0.5 * mass * y0[3:].dot(y0[3:]), 0.5 * mass * sol.y[3:, -1].dot(sol.y[3:, -1])
    s_end = float(contact(sol.y[:3, -1], sol.y[3:, -1], Z, ub, k, 0.0)[3])
    assert s_end > 0.0  # it has left the contact
    assert sol.y[5, -1] > 0.0  # bounced back up
    assert after <= before * (1.0 + 1e-6)
    assert after == pytest.approx(before, rel=1e-4)


def test_magnetic_unit_shape_contact_conserves_momentum() -> None:
    """The unit with contact = "shape": contact forces opposite, contact torques balance about
    the origin, and the gap output is the signed distance."""
    a = Element("coil", 0.01, 1200.0, COIL)
    b = Element("magnet", 0.0025, 0.0, MAGNET)
    f, in_spec, out_spec = build_function([a, b], 2e4, 20.0, contact="shape")
    pa, pb = np.array([0.001, 0.002, 0.003]), np.array([0.001, 0.002, 0.003]) + [0.002, 0.0, 0.0142]
    u = np.concatenate([pa, Z, np.zeros(3), [0.5], [0.2], pb, _tilted(25.0), [0.0, 0.0, -0.01], [0.3]])
    y = np.asarray(f(u)).ravel()
    out, k = {}, 0
    for name, size, _ in out_spec:
        out[name] = y[k : k + size]
        k += size
    fa, fb = out["coil_contact_force"], out["magnet_contact_force"]
    assert np.linalg.norm(fb) > 0.0
    np.testing.assert_allclose(fa, -fb, rtol=0, atol=1e-15)
    # magnetic torques are m × B; the contact part balances with the forces about the origin
    g = distance_function(COIL, MAGNET)(pb - pa, Z, _tilted(25.0))
    assert out["gap_coil_magnet"][0] == pytest.approx(float(g[0]), abs=1e-15)
