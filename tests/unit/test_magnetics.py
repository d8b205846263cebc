"""Point dipoles, the native magnetic block and the unilateral contact."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from cosim_models import MU0
from cosim_models.contact import contact_force
from cosim_models.magnetics import (
    K_DIPOLE,
    cylinder_volume,
    dipole_energy,
    dipole_field,
    dipole_force,
    dipole_torque,
    permanent_magnet_moment,
)

from cosim.units.magnetics import Element, magnetics_unit

# the paper's magnet: 1 T, 10 mm x 5 mm -> m ~ 0.31 A.m2; the coil ~ 1 A.m2
M_SCALE = permanent_magnet_moment(1.0, cylinder_volume(0.010, 0.005))


def _random_configurations(seed: int, count: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        m1 = rng.normal(size=3) * M_SCALE
        m2 = rng.normal(size=3) * M_SCALE
        direction = rng.normal(size=3)
        r = direction / np.linalg.norm(direction) * rng.uniform(0.01, 0.10)
        out.append((m1, m2, r))
    return out


CONFIGS = _random_configurations(seed=2022, count=8)


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix about the unit ``axis``."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


@pytest.mark.parametrize("m1, m2, r", CONFIGS)
def test_force_is_minus_gradient_of_energy(m1, m2, r) -> None:  # type: ignore[no-untyped-def]
    """F = -∇_r U with U = -m2·B1(r), by central differences (step 1e-5 |r|)."""
    h = 1e-5 * float(np.linalg.norm(r))
    grad = np.empty(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        grad[k] = (dipole_energy(m1, m2, r + e) - dipole_energy(m1, m2, r - e)) / (2.0 * h)
    force = dipole_force(m1, m2, r)
    assert force.shape == (3,)
    scale = float(np.linalg.norm(force))
    np.testing.assert_allclose(force, -grad, rtol=1e-6, atol=1e-6 * scale)


@pytest.mark.parametrize("m1, m2, r", CONFIGS)
def test_torque_is_m2_cross_b1_and_minus_angular_gradient(m1, m2, r) -> None:  # type: ignore[no-untyped-def]
    torque = dipole_torque(m1, m2, r)
    np.testing.assert_allclose(torque, np.cross(m2, dipole_field(m1, r)), rtol=1e-14, atol=0.0)
    # the torque is the virtual work of rotating m2: τ·ω = -dU/dθ for a rotation about ω
    scale = float(np.linalg.norm(torque))
    for axis in np.eye(3):
        dth = 1e-6
        du = dipole_energy(m1, _rotation(axis, dth) @ m2, r) - dipole_energy(
            m1, _rotation(axis, -dth) @ m2, r
        )
        assert float(torque @ axis) == pytest.approx(-du / (2.0 * dth), rel=1e-6, abs=1e-6 * scale)


@pytest.mark.parametrize("m1, m2, r", CONFIGS[:4])
def test_pair_force_obeys_third_law(m1, m2, r) -> None:  # type: ignore[no-untyped-def]
    """Force on m1 from m2 (offset -r) is the opposite of the force on m2 from m1."""
    f12 = dipole_force(m1, m2, r)
    f21 = dipole_force(m2, m1, -r)
    np.testing.assert_allclose(f21, -f12, rtol=1e-13, atol=1e-13 * float(np.linalg.norm(f12)))


def test_on_axis_field_and_force_closed_form() -> None:
    m = 0.3
    z = np.array([0.0, 0.0, 1.0])
    for r in (0.01, 0.02, 0.05, 0.1):
        b = dipole_field(m * z, r * z)
        np.testing.assert_allclose(b, [0.0, 0.0, MU0 * m / (2.0 * math.pi * r**3)], rtol=1e-14, atol=0.0)
        f = dipole_force(m * z, m * z, r * z)
        # coaxial, aligned dipoles attract: F_z = -3 μ0 m² / (2π r⁴) = -6 K m²/r⁴
        np.testing.assert_allclose(f, [0.0, 0.0, -6.0 * K_DIPOLE * m * m / r**4], rtol=1e-14, atol=0.0)


def test_far_field_force_scales_as_inverse_fourth_power() -> None:
    z = np.array([0.0, 0.0, 1.0])
    m1, m2 = 1.1 * z, 0.31 * z
    radii = np.geomspace(0.01, 1.0, 9)
    fz = np.array([dipole_force(m1, m2, r * z)[2] for r in radii])
    slope = np.diff(np.log(np.abs(fz))) / np.diff(np.log(radii))
    np.testing.assert_allclose(slope, -4.0, rtol=1e-12)
    assert dipole_force(m1, m2, 0.02 * z)[2] / dipole_force(m1, m2, 0.04 * z)[2] == pytest.approx(
        16.0, rel=1e-14
    )


def test_numpy_vectorised_and_casadi_backends_agree() -> None:
    m1 = np.stack([c[0] for c in CONFIGS], axis=1)
    m2 = np.stack([c[1] for c in CONFIGS], axis=1)
    r = np.stack([c[2] for c in CONFIGS], axis=1)
    vectorised = dipole_force(m1, m2, r)
    assert vectorised.shape == (3, len(CONFIGS))
    a, b, d = ca.SX.sym("a", 3), ca.SX.sym("b", 3), ca.SX.sym("d", 3)
    f = ca.Function("f", [a, b, d], [dipole_force(a, b, d)])
    for k, (c1, c2, rr) in enumerate(CONFIGS):
        single = dipole_force(c1, c2, rr)
        np.testing.assert_allclose(vectorised[:, k], single, rtol=1e-14, atol=0.0)
        sym = np.asarray(f(c1, c2, rr).full()).reshape(-1)
        np.testing.assert_allclose(sym, single, rtol=1e-13, atol=1e-13 * float(np.linalg.norm(single)))


# ---------------------------------------------------------------------------
# native magnetic block


def _block_inputs(unit, poses: dict[str, tuple]) -> np.ndarray:  # type: ignore[no-untyped-def]
    u = np.zeros(unit.n_inputs)
    for name, (pos, axis, vel, moment) in poses.items():
        u[unit.inputs[f"{name}_position"].slice] = pos
        u[unit.inputs[f"{name}_axis"].slice] = axis
        u[unit.inputs[f"{name}_velocity"].slice] = vel
        u[unit.inputs[f"{name}_moment"].slice] = moment
    return u


def _port(unit, y: np.ndarray, name: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    return y[unit.outputs_[name].slice]


def _unit_axis(v) -> np.ndarray:  # type: ignore[no-untyped-def]
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


THREE = {
    "coil": ((0.0, 0.0, 0.0), _unit_axis((0.1, 0.0, -1.0)), (0.0, 0.0, 0.0), 1.09),
    "magnet": ((0.004, -0.003, -0.022), _unit_axis((0.0, 0.2, 1.0)), (0.0, 0.0, 0.05), 0.31),
    "other": ((0.03, 0.02, -0.01), _unit_axis((1.0, 1.0, 0.3)), (0.0, 0.0, 0.0), 0.31),
}


@pytest.fixture
def three_element_unit():  # type: ignore[no-untyped-def]
    elements = [Element("coil", 0.010), Element("magnet", 0.0025), Element("other", 0.0025)]
    unit = magnetics_unit("magnetics", elements, 2000.0, 0.5)
    unit.initialize(0.0)
    return unit


def test_block_pair_forces_sum_to_zero_and_match_dipole_law(three_element_unit) -> None:  # type: ignore[no-untyped-def]
    unit = three_element_unit
    poses = dict(THREE)
    # coil and magnet overlap: centre distance 11.2 mm < contact distance 10 + 2.5 mm
    poses["magnet"] = ((0.001, -0.002, -0.011), *THREE["magnet"][1:])
    unit.set_inputs(_block_inputs(unit, poses))
    y = unit.outputs()
    names = list(poses)
    fmag = {n: _port(unit, y, f"{n}_magnetic_force") for n in names}
    fcon = {n: _port(unit, y, f"{n}_contact_force") for n in names}
    ftot = {n: _port(unit, y, f"{n}_force") for n in names}
    scale = max(float(np.linalg.norm(f)) for f in fmag.values())
    assert scale > 0.0
    for kind in (fmag, fcon, ftot):
        total = sum(kind.values())
        np.testing.assert_allclose(total, 0.0, rtol=0.0, atol=1e-15 * scale)
    for n in names:
        np.testing.assert_allclose(ftot[n], fmag[n] + fcon[n], rtol=1e-15, atol=0.0)
    # the contact between coil and magnet is active and pushes them apart
    r = np.asarray(poses["magnet"][0]) - np.asarray(poses["coil"][0])
    assert float(fcon["magnet"] @ r) > 0.0
    np.testing.assert_array_equal(fcon["other"], 0.0)  # "other" touches nobody
    # magnetic force on each element equals the sum of the pairwise dipole law
    moments = {n: poses[n][3] * np.asarray(poses[n][1]) for n in names}
    pos = {n: np.asarray(poses[n][0], dtype=float) for n in names}
    for n in names:
        expected = sum(dipole_force(moments[o], moments[n], pos[n] - pos[o]) for o in names if o != n)
        np.testing.assert_allclose(fmag[n], expected, rtol=1e-12, atol=1e-14 * scale)


def test_block_two_elements_third_law_is_exact() -> None:
    unit = magnetics_unit("m2", [Element("a", 0.01), Element("b", 0.0025)], 1000.0, 0.1)
    unit.initialize(0.0)
    rng = np.random.default_rng(5)
    for _ in range(10):
        poses = {
            n: (
                rng.uniform(-0.03, 0.03, 3),
                _unit_axis(rng.normal(size=3)),
                rng.normal(size=3) * 0.1,
                rng.uniform(-1, 1),
            )
            for n in ("a", "b")
        }
        unit.set_inputs(_block_inputs(unit, poses))
        y = unit.outputs()
        for port in ("force", "magnetic_force", "contact_force"):
            np.testing.assert_array_equal(_port(unit, y, f"a_{port}"), -_port(unit, y, f"b_{port}"))


def test_block_total_angular_momentum_is_conserved(three_element_unit) -> None:  # type: ignore[no-untyped-def]
    """Σ (p_i × F_i + τ_i) = 0 for dipole-dipole interactions (no external torque)."""
    unit = three_element_unit
    unit.set_inputs(_block_inputs(unit, THREE))
    y = unit.outputs()
    total = np.zeros(3)
    scale = 0.0
    for n, (pos, *_rest) in THREE.items():
        f = _port(unit, y, f"{n}_magnetic_force")
        tau = _port(unit, y, f"{n}_torque")
        total += np.cross(np.asarray(pos), f) + tau
        scale = max(scale, float(np.linalg.norm(tau)))
    assert scale > 0.0
    np.testing.assert_allclose(total, 0.0, atol=1e-12 * scale)


def test_block_distance_and_gap_outputs(three_element_unit) -> None:  # type: ignore[no-untyped-def]
    unit = three_element_unit
    unit.set_inputs(_block_inputs(unit, THREE))
    y = unit.outputs()
    d = float(np.linalg.norm(np.asarray(THREE["magnet"][0]) - np.asarray(THREE["coil"][0])))
    assert _port(unit, y, "distance_coil_magnet")[0] == pytest.approx(d, rel=1e-15)
    assert _port(unit, y, "gap_coil_magnet")[0] == pytest.approx(d - 0.0125, rel=1e-14)
    # no pair is in contact in this configuration
    for n in THREE:
        np.testing.assert_array_equal(_port(unit, y, f"{n}_contact_force"), 0.0)


# ---------------------------------------------------------------------------
# contact


K_C, C_C, D_C = 2000.0, 0.5, 0.0125  # [N/m], [N.s/m], [m]


@pytest.mark.parametrize("distance", [0.0126, 0.02, 0.1])
def test_contact_force_is_zero_outside_contact(distance: float) -> None:
    direction = _unit_axis((0.3, -0.4, 1.0))
    for dv in (np.zeros(3), -direction * 0.5, direction * 0.5):  # approaching fast too
        f = contact_force(direction * distance, dv, D_C, K_C, C_C)
        np.testing.assert_array_equal(f, 0.0)


@pytest.mark.parametrize("depth", [1e-6, 1e-4, 1e-3])
def test_contact_force_pushes_apart_inside_contact(depth: float) -> None:
    direction = _unit_axis((0.3, -0.4, 1.0))
    r = direction * (D_C - depth)
    # at rest: a pure spring along r, on element 2 away from element 1
    f = contact_force(r, np.zeros(3), D_C, K_C, C_C)
    np.testing.assert_allclose(f, K_C * depth * direction, rtol=1e-9, atol=0.0)
    # approaching (dv against r): penetration rate adds damping
    approach = 0.01
    f = contact_force(r, -approach * direction, D_C, K_C, C_C)
    np.testing.assert_allclose(f, (K_C * depth + C_C * approach) * direction, rtol=1e-9, atol=0.0)
    # separating fast: the damper would pull, the clamp makes it zero, never attractive
    f = contact_force(r, 10.0 * direction, D_C, K_C, C_C)
    assert float(f @ direction) >= 0.0
    np.testing.assert_array_equal(f, 0.0)


def test_contact_force_casadi_backend_matches_numpy() -> None:
    r, dv = ca.SX.sym("r", 3), ca.SX.sym("dv", 3)
    f = ca.Function("fc", [r, dv], [contact_force(r, dv, D_C, K_C, C_C)])
    direction = _unit_axis((1.0, 2.0, -0.5))
    for dist, vel in ((0.012, -0.02), (0.012, 0.0), (0.0124, 0.3), (0.013, -1.0)):
        ref = contact_force(direction * dist, direction * vel, D_C, K_C, C_C)
        got = np.asarray(f(direction * dist, direction * vel).full()).reshape(-1)
        np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-18)
