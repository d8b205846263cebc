"""Finite-size magnetic elements (models/finite.py, docs/magnetics.md): exact fields of cylinders and loops."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from cosim_models import MU0
from cosim_models import finite as fin
from cosim_models.magnetics import dipole_force, electromagnet_moment
from scipy.integrate import quad
from scipy.spatial.transform import Rotation
from scipy.special import j1

from cosim.config import params

FINE = fin.Mesh(magnet_cells=4096, core_cells=512, loop_segments=48)


@pytest.fixture(scope="module")
def n52() -> fin.MagnetGeometry:
    return fin.magnet_geometry(params.load("n52_d10h5", "permanent_magnet").values)


@pytest.fixture(scope="module")
def coil() -> fin.CoilGeometry:
    return fin.coil_geometry(params.load("paper_coil", "coil").values)


def _n52_moment(geom: fin.MagnetGeometry) -> float:
    return 1.0 / MU0 * geom.volume  # the paper's B_r = 1 T


def coaxial_force(radius: float, height: float, magnetisation: float, d: float) -> float:
    """Axial force [N] between two equal coaxial cylinders (independent closed form, charge model).

    Each face is a disc of surface charge ±M; two coaxial discs of radius R at
    separation s repel with f(s) = μ0 σ σ' π R² ∫ J1(kR)² e^(-ks) / k dk.
    """

    def f(s: float) -> float:
        val, _ = quad(lambda k: j1(k * radius) ** 2 * math.exp(-k * s) / k, 0.0, math.inf, limit=400)
        return MU0 * math.pi * radius**2 * val

    za, zb = (0.5 * height, -0.5 * height), (d + 0.5 * height, d - 0.5 * height)
    signs = (1.0, -1.0)
    return sum(
        si * sj * magnetisation**2 * math.copysign(1.0, zj - zi) * f(abs(zj - zi))
        for zi, si in zip(za, signs, strict=True)
        for zj, sj in zip(zb, signs, strict=True)
    )


def _axial(d: np.ndarray) -> np.ndarray:
    d = np.atleast_1d(np.asarray(d, dtype=float))
    return np.vstack([d, np.zeros_like(d), np.zeros_like(d), np.zeros_like(d)])


def test_each_part_has_unit_dipole_moment(n52, coil):
    """Parts are built with 1 A·m², so finite elements carry exactly the dipole model's moments."""
    for geom in (n52, coil):
        for part in fin._source_parts(geom):
            assert part.dipole_moment[2] == pytest.approx(1.0, rel=1e-12)
            assert np.linalg.norm(part.dipole_moment[:2]) < 1e-15


@pytest.mark.parametrize("current", [-0.41, -0.02, 0.0, 1e-6, 0.003, 0.05, 0.41, 3.0])
def test_coil_current_inverts_the_moment_law(coil, current):
    m = electromagnet_moment(
        current, coil.turns, coil.area, coil.core_remanence, coil.core_volume, coil.core_current_scale
    )
    assert fin.coil_current_from_moment(np.array(m), coil) == pytest.approx(current, rel=1e-12, abs=1e-15)
    x = ca.SX.sym("m")
    f = ca.Function("i", [x], [fin.coil_current_from_moment(x, coil)])
    assert float(f(m)) == pytest.approx(current, rel=1e-12, abs=1e-15)
    s, c = fin.part_moments(coil, np.array(m))
    assert float(s + c) == pytest.approx(m, rel=1e-14, abs=1e-15)
    assert float(s) == pytest.approx(coil.turns * coil.area * current, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("d", [0.006, 0.010, 0.030])
def test_coaxial_n52_force_matches_the_closed_form(n52, d):
    """magpylib's meshed force vs the independent charge-model integral, within the mesh error estimate."""
    m = _n52_moment(n52)
    q = _axial(d)
    F, _ = fin.pair_force_torque(n52, n52, m, m, q, FINE)
    exact = coaxial_force(0.5 * n52.diameter, n52.height, 1.0 / MU0, d)
    err, _ = fin.mesh_error(n52, n52, q, FINE)
    assert abs(F[0, 2] - exact) <= err[0] * abs(exact) + 1e-12
    assert abs(F[0, 2] - exact) / abs(exact) < 0.01


def test_far_field_agrees_with_the_dipole_within_one_percent_beyond_100_mm(n52):
    """Every relative pose, 100-300 mm: |F_finite - F_dipole| < 1 % |F_dipole| (at 60 mm it is 2.3 %, see next test)."""
    m = _n52_moment(n52)
    rng = np.random.default_rng(0)
    n = 12
    q = np.vstack(
        [
            rng.uniform(0.1, 0.3, n),
            rng.uniform(0, 0.5 * np.pi, n),
            rng.uniform(-0.7, 0.7, n),
            rng.uniform(-0.7, 0.7, n),
        ]
    )
    F, _ = fin.pair_force_torque(n52, n52, m, m, q, fin.Mesh(magnet_cells=512))
    r, ub = fin.local_geometry(q)
    ez = np.zeros_like(r)
    ez[2] = 1.0
    Fd = dipole_force(m * ez, m * ub, r).T
    rel = np.linalg.norm(F - Fd, axis=1) / np.linalg.norm(Fd, axis=1)
    assert rel.max() < 0.01


def test_near_far_field_deviation_is_the_octupole_correction(n52):
    """On the axis the finite/dipole force ratio is 1 + (5/3)(h² - 3R²)/d² + O(d⁻⁴) (two equal cylinders).

    For Ø10 x 5 mm this is -2.3 % at 60 mm: the dipole force is within 1 % only beyond about 91 mm.
    """
    m = _n52_moment(n52)
    d = np.array([0.06, 0.09, 0.15])
    F, _ = fin.pair_force_torque(n52, n52, m, m, _axial(d), FINE)
    ratio = F[:, 2] / (-6.0 * MU0 / (4 * math.pi) * m * m / d**4)
    predicted = (5.0 / 3.0) * (n52.height**2 - 3 * (0.5 * n52.diameter) ** 2) / d**2
    assert np.all(np.abs((ratio - 1.0) / predicted - 1.0) < 0.05)
    assert ratio[0] - 1.0 < -0.02  # at 60 mm the dipole is off by more than 2 %


def _world_forces(src, tgt, m_src, m_tgt, r, u_src, u_tgt, mesh):
    """Force [N] and torque [N·m] on the target (world frame), by the unit's own pose reduction."""
    from cosim.units.finite import pair_world

    f, t, _ = pair_world(src, tgt, r, u_src, u_tgt, m_src, m_tgt, mesh)
    return f, t


@pytest.mark.parametrize("d", [0.0146, 0.025])
def test_newtons_third_law_to_the_mesh_accuracy(n52, coil, d):
    """F on the magnet (magnet meshed) = -F on the coil (coil meshed); τ_a + τ_b + r x F_b = 0."""
    mesh = fin.Mesh()
    m_coil = electromagnet_moment(0.41, coil.turns, coil.area, coil.core_remanence, coil.core_volume, 0.05)
    m_mag = _n52_moment(n52)
    ua = np.array([0.0, 0.0, 1.0])
    theta, tilt = 0.4, 0.4
    r = d * np.array([math.sin(theta), 0.0, math.cos(theta)])
    ub = np.array([math.sin(tilt), -0.2, math.cos(tilt)])
    ub /= np.linalg.norm(ub)
    f_mag, t_mag = _world_forces(coil, n52, m_coil, m_mag, r, ua, ub, mesh)  # magnet is the target
    f_coil, t_coil = _world_forces(n52, coil, m_mag, m_coil, -r, ub, ua, mesh)  # coil is the target
    q_mag = np.array([[d], [theta], [0], [0]])  # pose for the error estimate: magnet meshed
    e_mag, et_mag = fin.mesh_error(coil, n52, q_mag, mesh)
    pose = fin.canonical_pose((-r).reshape(3, 1), ub.reshape(3, 1), ua.reshape(3, 1))
    q_coil = np.array([pose["d"], pose["theta"], pose["u_rho"], pose["u_phi"]], dtype=float)
    e_coil, et_coil = fin.mesh_error(n52, coil, q_coil, mesh)
    scale = np.linalg.norm(f_mag)
    assert np.linalg.norm(f_mag + f_coil) <= (e_mag[0] + e_coil[0]) * scale
    total = t_mag + t_coil + np.cross(r, f_mag)  # angular momentum about the coil's centre
    assert np.linalg.norm(total) <= (et_mag[0] + et_coil[0]) * scale * d + (e_mag[0] + e_coil[0]) * scale * d


def test_force_converges_as_the_mesh_is_refined(n52):
    """Tilted N52 pair at 8 mm: doubling every division cuts the error at least in half, down to < 1e-4."""
    m = _n52_moment(n52)
    q = np.array([[0.008], [0.5], [0.3], [0.1]])
    meshes = [fin.Mesh(magnet_cells=(6, 2, 2)).refined(2**k) for k in range(5)]
    forces = [fin.pair_force_torque(n52, n52, m, m, q, mesh)[0][0] for mesh in meshes]
    ref = forces[-1]
    errors = [np.linalg.norm(f - ref) / np.linalg.norm(ref) for f in forces[:-1]]
    assert all(b < a / 2 for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-4


def test_winding_loops_converge_to_the_continuous_solenoid(n52, coil):
    """N loops -> a uniformly magnetised cylinder shell (the same surface current, an independent closed form)."""
    import magpylib as magpy

    q = np.array([[0.016], [0.3], [0.2], [0.0]])
    dw = coil.winding_diameter
    sheet = magpy.magnet.Cylinder(
        dimension=(dw, coil.length), magnetization=(0, 0, 1.0 / (math.pi * dw**2 / 4 * coil.length))
    )
    r, ub = fin.local_geometry(q)
    target = magpy.magnet.Cylinder(
        dimension=(n52.diameter, n52.height), magnetization=(0, 0, 1.0 / n52.volume)
    )
    target.position = np.repeat(r.T, 2, axis=0)
    target.orientation = Rotation.concatenate([fin._rotations(ub)] * 2)
    ref = magpy.getFT(sheet, target, meshing=512, eps=fin.FD_STEP, squeeze=False)[0][0, 0]
    errors = []
    for n in (5, 10, 20, 40):
        g = dataclasses.replace(coil, loops=n)
        F, _ = fin.pair_terms(g, n52, q, fin.Mesh(magnet_cells=512))
        errors.append(np.linalg.norm(F[0, 0, 0] - ref) / np.linalg.norm(ref))
    assert all(b < a / 3 for a, b in zip(errors, errors[1:], strict=False))  # O(1/n²): 4x per doubling
    assert errors[2] < 0.005  # the default 20 loops: within 0.5 %


def test_touching_distance_of_simple_contacts(n52, coil):
    """Coaxial: sum of half-lengths; side by side: sum of radii; tilted on the axis: corner on the face."""
    ra, ha = 0.5 * coil.winding_diameter, 0.5 * coil.length
    rb, hb = 0.5 * n52.diameter, 0.5 * n52.height
    beta = 0.3
    q = np.array([[1, 1, 1], [0, 0.5 * math.pi, 0], [0, 0, math.sin(beta)], [0, 0, 0]], dtype=float)
    dt = fin.touching_distance(coil, n52, q)
    expected = [ha + hb, ra + rb, ha + hb * math.cos(beta) + rb * math.sin(beta)]
    assert dt == pytest.approx(expected, rel=1e-8)
    assert fin.overlap(coil, n52, np.array([[0.0124, 0.0126], [0, 0], [0, 0], [0, 0]])).tolist() == [
        True,
        False,
    ]


def test_pose_reduction_is_invariant_under_rotations_and_axis_flips(n52, coil):
    """Rotating the whole scene rotates the force; flipping an axis and its moment changes nothing."""
    mesh = fin.Mesh(magnet_cells=64)
    m_coil, m_mag = 1.1, _n52_moment(n52)
    r = np.array([0.004, 0.012, -0.011])
    ua = np.array([0.1, 0.3, -0.9])
    ua /= np.linalg.norm(ua)
    ub = np.array([0.5, 0.2, -0.7])
    ub /= np.linalg.norm(ub)
    f0, t0 = _world_forces(coil, n52, m_coil, m_mag, r, ua, ub, mesh)
    rot = Rotation.from_rotvec([0.3, -1.1, 0.7])
    f1, t1 = _world_forces(coil, n52, m_coil, m_mag, rot.apply(r), rot.apply(ua), rot.apply(ub), mesh)
    assert np.linalg.norm(f1 - rot.apply(f0)) < 1e-9 * np.linalg.norm(f0)
    assert np.linalg.norm(t1 - rot.apply(t0)) < 1e-9 * np.linalg.norm(t0)
    f2, t2 = _world_forces(coil, n52, -m_coil, -m_mag, r, -ua, -ub, mesh)
    assert np.linalg.norm(f2 - f0) < 1e-9 * np.linalg.norm(f0)
    assert np.linalg.norm(t2 - t0) < 1e-9 * np.linalg.norm(t0)
