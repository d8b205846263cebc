"""The finite-size magnetics unit and its map (cosim/units/finite.py, cosim/units/finite_map.py; docs/magnetics.md)."""

from __future__ import annotations

import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest
from cosim_models import MU0

from cosim.config import params
from cosim.units import finite as fb
from cosim.units import finite_map as fm
from cosim.units.magnetics import magnetics_unit

K, C = 2e4, 20.0  # contact stiffness [N/m] and damping [N·s/m]


@pytest.fixture(scope="module")
def psets():
    return {"coil": params.load("paper_coil", "coil"), "target": params.load("n52_d10h5", "permanent_magnet")}


@pytest.fixture(scope="module")
def elements(psets):
    return fb.scene_elements(psets, ["coil", "target"])


@pytest.fixture(scope="module")
def geometry(psets):
    return fb.geometry_from_parameter_sets(psets, ["coil", "target"], loops=8)  # fewer loops: a faster map


@pytest.fixture(scope="module")
def small_map(geometry):
    """A coarse map of the coil-N52 pair over a guidance-like box (clearance 0-6 mm)."""
    box = fm.MapBox((0.0, 0.2, -0.1, -0.3), (0.006, 0.7, 0.4, 0.1), (6, 5, 4, 4), (10, 8, 8))
    s, t = fb.roles("coil", "target", geometry)
    return fm.build_map(geometry[s], geometry[t], box, validation_points=80, seed=1)


def _inputs(unit, values: dict[str, np.ndarray]) -> np.ndarray:
    u = np.zeros(unit.n_inputs)
    for name, port in unit.inputs.items():
        u[port.slice] = values.get(name, 0.0)
    return u


def _pose_inputs(d: float, theta: float, tilt: float, m_coil: float = 1.1) -> dict[str, np.ndarray]:
    """Coil at the origin with axis z, the N52 at distance d, angle theta, its axis tilted."""
    m_mag = 1.0 / MU0 * math.pi * 0.005**2 * 0.005
    return {
        "coil_position": np.zeros(3),
        "coil_axis": np.array([0.0, 0.0, 1.0]),
        "coil_moment": np.array([m_coil]),
        "coil_current": np.array([0.41]),
        "target_position": d * np.array([math.sin(theta) * 0.6, math.sin(theta) * 0.8, math.cos(theta)]),
        "target_axis": np.array([math.sin(tilt), 0.0, math.cos(tilt)]),
        "target_moment": np.array([m_mag]),
        "target_velocity": np.array([0.0, 0.0, -0.1]),
    }


def _split(unit, y: np.ndarray) -> dict[str, np.ndarray]:
    return {name: y[p.slice] for name, p in unit.outputs_.items()}


def test_ports_are_those_of_the_dipole_unit(elements, geometry, small_map):
    dip = magnetics_unit("magnetics", elements, K, C)
    direct = fb.finite_unit("magnetics", elements, K, C, geometry)
    mapped = fb.finite_unit("magnetics", elements, K, C, geometry, maps={("coil", "target"): small_map})
    for unit in (direct, mapped):
        for mine, theirs in ((unit.inputs, dip.inputs), (unit.outputs_, dip.outputs_)):
            assert [(p.name, p.size, p.unit, p.offset) for p in mine.values()] == [
                (p.name, p.size, p.unit, p.offset) for p in theirs.values()
            ]


def test_far_apart_the_finite_unit_gives_the_dipole_unit_outputs(elements, geometry):
    """At 300 mm the finite-size correction is below 1 % (force and torque), contact and gaps are identical."""
    dip = magnetics_unit("magnetics", elements, K, C)
    direct = fb.finite_unit("magnetics", elements, K, C, geometry)
    u = _inputs(dip, _pose_inputs(0.3, 0.5, 0.3))
    yd = _split(dip, np.asarray(dip.function(u)).ravel())
    yf = _split(direct, direct.evaluate(u))  # type: ignore[attr-defined]
    for name in ("coil_magnetic_force", "target_magnetic_force", "coil_torque", "target_torque"):
        assert np.linalg.norm(yf[name] - yd[name]) < 0.01 * np.linalg.norm(yd[name])
    for name in ("distance_coil_target", "gap_coil_target", "coil_contact_force"):
        assert np.allclose(yf[name], yd[name], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("d", [0.011, 0.016])
def test_direct_unit_conserves_momentum_and_angular_momentum(elements, geometry, d):
    """Pair forces cancel to rounding; Σ τ + Σ p x F = 0 (action and reaction, also in overlap)."""
    direct = fb.finite_unit("magnetics", elements, K, C, geometry)
    x = _pose_inputs(d, 0.4, 0.3)
    x["coil_position"] = np.array([0.01, -0.02, 0.03])
    x["target_position"] = x["target_position"] + x["coil_position"]
    y = _split(direct, direct.evaluate(_inputs(direct, x)))  # type: ignore[attr-defined]
    f_c, f_t = y["coil_magnetic_force"], y["target_magnetic_force"]
    assert np.linalg.norm(f_c + f_t) <= 1e-14 * np.linalg.norm(f_c)
    total = (
        y["coil_torque"]
        + y["target_torque"]
        + np.cross(x["coil_position"], f_c)
        + np.cross(x["target_position"], f_t)
    )
    assert np.linalg.norm(total) <= 1e-12 * np.linalg.norm(f_c) * d


def test_map_reproduces_the_direct_computation_within_its_stated_error(small_map):
    """On poses the map was not built from (another seed than its validation), per term."""
    assert 0.0 < small_map.force_error < 0.5 and 0.0 < small_map.torque_error < 0.5
    q = fm.physical_poses(small_map.source, small_map.target, small_map.box.sample(60, seed=123))
    ef, et = fm.map_errors(small_map, q)
    assert ef.max() <= small_map.force_error
    assert et.max() <= small_map.torque_error


def test_map_unit_matches_the_direct_unit_within_the_stated_error(elements, geometry, small_map):
    """The CasADi map unit (world frame, signs, strengths) against the direct unit, inside the box."""
    direct = fb.finite_unit("magnetics", elements, K, C, geometry)
    mapped = fb.finite_unit("magnetics", elements, K, C, geometry, maps={("coil", "target"): small_map})
    rng = np.random.default_rng(7)
    for _ in range(6):
        c, theta, tilt = rng.uniform(0.0005, 0.005), rng.uniform(0.25, 0.6), rng.uniform(0.0, 0.3)
        qc = np.array([[c], [theta], [math.sin(tilt)], [0.0]])
        d = float(fm.physical_poses(small_map.source, small_map.target, qc)[0, 0])
        x = _pose_inputs(d, theta, tilt)
        x["target_axis"] = _tilted_in_plane(x, tilt)  # u_rho = sin(tilt), u_phi = 0, as qc
        u = _inputs(direct, x)
        yd = _split(direct, direct.evaluate(u))  # type: ignore[attr-defined]
        ym = _split(mapped, np.asarray(mapped.function(u)).ravel())  # type: ignore[attr-defined]
        f = yd["target_magnetic_force"]
        assert np.linalg.norm(ym["target_magnetic_force"] - f) <= small_map.force_error * np.linalg.norm(f)
        assert (
            np.linalg.norm(ym["target_torque"] - yd["target_torque"])
            <= small_map.torque_error * np.linalg.norm(f) * d
        )


def _tilted_in_plane(x: dict[str, np.ndarray], tilt: float) -> np.ndarray:
    """The target's axis tilted by ``tilt`` from z towards its own offset direction (u_phi = 0)."""
    r = x["target_position"]
    e_rho = np.array([r[0], r[1], 0.0]) / np.hypot(r[0], r[1])
    return math.sin(tilt) * e_rho + math.cos(tilt) * np.array([0.0, 0.0, 1.0])


def test_map_unit_is_a_casadi_function_with_derivatives_and_c_code(elements, geometry, small_map, tmp_path):
    """Usable inside an FMU or an OCP: exact Jacobian, and generated C code compiles and agrees."""
    mapped = fb.finite_unit("magnetics", elements, K, C, geometry, maps={("coil", "target"): small_map})
    f = mapped.function  # type: ignore[attr-defined]
    x = _pose_inputs(0.016, 0.4, 0.2)
    u0 = _inputs(mapped, x)
    sym = ca.MX.sym("u", f.size1_in(0))
    jac = ca.Function("dfdu", [sym], [ca.jacobian(f(sym), sym)])
    J = jac(u0).full()
    k = mapped.inputs["target_position"].offset
    h = 1e-7
    du = np.zeros_like(u0)
    du[k] = h
    fd = (np.asarray(f(u0 + du)).ravel() - np.asarray(f(u0 - du)).ravel()) / (2 * h)
    col = J[:, k]
    assert np.all(np.isfinite(J))
    assert np.linalg.norm(col - fd) <= 1e-5 * np.linalg.norm(fd)
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    c_file = tmp_path / "finite_magnetics.c"
    cg = ca.CodeGenerator(c_file.name, {"with_header": False})
    cg.add(f)
    cg.generate(str(tmp_path) + "/")
    lib = tmp_path / "finite_magnetics.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-o", str(lib), str(c_file), "-lm"], check=True)
    ext = ca.external(f.name(), str(lib))
    assert np.allclose(np.asarray(ext(u0)).ravel(), np.asarray(f(u0)).ravel(), rtol=1e-12, atol=1e-15)


def test_explored_box_covers_the_poses_it_was_built_from(geometry):
    s, t = fb.roles("coil", "target", geometry)
    rng = np.random.default_rng(3)
    q = np.vstack(
        [
            rng.uniform(0.011, 0.03, 40),
            rng.uniform(0.2, 0.6, 40),
            rng.uniform(0, 0.4, 40),
            rng.uniform(-0.2, 0, 40),
        ]
    )
    qc = fm.clearance_coordinates(geometry[s], geometry[t], q)
    box = fm.explored_box(qc)
    assert box.contains(qc).all()
    assert box.lo[0] == 0.0  # some of the poses overlap: the box reaches contact
    assert not box.contains(qc + np.array([[0.0], [1.0], [0.0], [0.0]])).any()
