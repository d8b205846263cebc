"""Finite-size magnetic elements: exact fields of cylinders and current loops (docs/physics.md, "Validity of the dipole model").

The point-dipole model of :mod:`cosim_models.magnetics` holds far from the
elements; at contact distances it is off by tens of percent.  This module
gives the reference for the close range, computed with magpylib (closed-form
fields of uniformly magnetised cylinders and of circular current loops; force
and torque on a meshed target by :func:`magpylib.getFT`).

Element geometry (SI units: [m], [T], [A], [A·m²]):

* a permanent magnet (:class:`MagnetGeometry`) is a uniformly, axially
  magnetised cylinder of ``diameter`` x ``height``;
* a coil (:class:`CoilGeometry`) is its winding, ``loops`` coaxial circular
  current loops spread evenly over ``length`` (loop ``k`` at the centre of
  the ``k``-th of ``loops`` equal slices), of diameter ``2 sqrt(S/π)`` so that
  their moment is exactly the paper's ``N i S``, plus its core, a uniformly
  magnetised cylinder ``core_diameter`` x ``core_length`` whose moment is the
  core term ``M_r V tanh(i/i_ref)`` of
  :func:`cosim_models.magnetics.electromagnet_moment`.

Every element is a sum of *parts* (magnet: one; coil: solenoid and core).
Each part is built with unit moment (1 A·m² along the element's axis), so a
finite element has exactly the dipole moment of the dipole model and the two
models agree in the far field by construction.  The force between two
elements is bilinear in the part moments (superposition), so a pair is
described by ``n_a x n_b`` unit-moment *terms*: ``F = Σ_jk s_aj s_bk F_jk``
with the part moments ``s`` of :func:`part_moments`.

Poses.  Cylinders are symmetric about their axis and about their mid-plane,
so the relative pose of a target element ``b`` seen from a source element
``a`` reduces to four numbers (:func:`canonical_pose`): the centre distance
``d``, the polar angle ``theta`` in [0, π/2] of ``r = p_b - p_a`` from
``a``'s axis, and the components ``u_rho``, ``u_phi`` of ``b``'s axis along
``e_rho`` (towards ``b`` across ``a``'s axis) and ``e_phi = u_a x e_rho``;
axis flips are absorbed into the signs of the part moments.  Forces and
torques are computed in this local frame ``(e_rho, e_phi, u_a)``.  The torque
on ``b`` is about its centre (as ``m x B`` in the dipole model); the source's
force and torque follow from action and reaction: ``F_a = -F_b``,
``τ_a = -τ_b - r x F_b`` (exact for magnetostatic interactions of rigid
bodies).

Mesh (:class:`Mesh`).  Fields of sources are exact; the target is cut into
cells (magnets, cores: ``F = Σ (∇B)·m_cell``) and segments (loops:
``F = Σ I dl x B``).  The mesh error is estimated by refinement
(:func:`mesh_error`): twice the change of the force when every division is
doubled, which bounds the error of a method of order >= 1.

Contact.  :func:`touching_distance` is the exact centre distance at which
two elements' cylinders touch; :func:`admissible` moves poses that a
centre-distance contact model admits but the real bodies cannot reach
(interpenetration) to the touching pose along the line of centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import magpylib as magpy
import numpy as np
from scipy.spatial.transform import Rotation

from . import vec as v
from .magnetics import core_moment_constants, dipole_force, dipole_torque, remanent_magnetisation

FD_STEP = 1e-6
"""Finite-difference step [m] of the field gradient on magnet cells (1e-4 of the smallest element size)."""

BATCH = 1000
"""Poses per magpylib call (bounds the memory of one call)."""

ROUNDS = 40
"""Pattern-search rounds of :func:`touching_distance`."""

GOLDEN = 70
"""Golden-section steps along each ridge in :func:`touching_distance`."""


@dataclass(frozen=True)
class MagnetGeometry:
    """An axially magnetised cylinder magnet: ``diameter`` [m], ``height`` [m]."""

    diameter: float
    height: float

    @property
    def volume(self) -> float:
        return math.pi * (0.5 * self.diameter) ** 2 * self.height

    @property
    def parts(self) -> tuple[str, ...]:
        return ("magnet",)


@dataclass(frozen=True)
class CoilGeometry:
    """A cored electromagnet: winding (current loops) plus core (magnetised cylinder).

    ``turns`` [1], ``area`` S [m²] (the paper's solenoid area), ``length`` of
    the winding [m], ``core_diameter`` [m], ``core_length`` [m],
    ``core_remanence`` B_r [T], ``core_volume`` [m³] and
    ``core_current_scale`` i_ref [A] of the moment law, ``loops``: number of
    current loops that represent the winding (a discretisation setting).
    """

    turns: float
    area: float
    length: float
    core_diameter: float
    core_length: float
    core_remanence: float
    core_volume: float
    core_current_scale: float
    loops: int = 20

    @property
    def winding_diameter(self) -> float:
        """Loop diameter [m] whose area is S, so the loops' moment is N i S."""
        return 2.0 * math.sqrt(self.area / math.pi)

    @property
    def parts(self) -> tuple[str, ...]:
        return ("solenoid", "core")

    @property
    def solenoid_per_current(self) -> float:
        """N S [A·m²/A]."""
        return self.turns * self.area

    @property
    def core_saturation_moment(self) -> float:
        """M_r V_core [A·m²]."""
        return remanent_magnetisation(self.core_remanence) * self.core_volume


Geometry = MagnetGeometry | CoilGeometry


def magnet_geometry(values: dict[str, float]) -> MagnetGeometry:
    """Geometry of a permanent magnet from its parameter-set values (``diameter``, ``height``)."""
    return MagnetGeometry(float(values["diameter"]), float(values["height"]))


def coil_geometry(values: dict[str, float], loops: int = 20, core_law: str = "paper") -> CoilGeometry:
    """Geometry of a coil from its parameter-set values.

    Uses ``turns``, ``area``, ``length``, ``diameter`` (core diameter),
    ``core_volume``, ``core_remanence``, ``core_current_scale``; the winding
    and the core share ``length``.  ``core_law = "soft_iron"``: the core's moment law is the
    soft-iron one, same form ``b tanh(i/c)`` (:func:`cosim_models.magnetics.core_moment_constants`;
    its residual after switch-off is not part of the inversion and must be zero).
    """
    if core_law != "paper":
        if values.get("core_residual", 0.0) != 0.0:
            raise ValueError("the finite law needs core_residual = 0 with the soft_iron core law")
        remanence, scale = core_moment_constants(values, core_law)
        values = {**values, "core_remanence": remanence, "core_current_scale": scale}
    return CoilGeometry(
        turns=float(values["turns"]),
        area=float(values["area"]),
        length=float(values["length"]),
        core_diameter=float(values["diameter"]),
        core_length=float(values["length"]),
        core_remanence=float(values["core_remanence"]),
        core_volume=float(values["core_volume"]),
        core_current_scale=float(values["core_current_scale"]),
        loops=int(loops),
    )


Cells = int | tuple[int, int, int]


@dataclass(frozen=True)
class Mesh:
    """Discretisation of targets: cells per magnet and per core, segments per loop.

    ``magnet_cells`` and ``core_cells``: a target number of cells (magpylib
    chooses near-cubic divisions) or the divisions ``(n_phi, n_r, n_h)``
    along the arc, the radius and the height; ``loop_segments`` per current
    loop.
    """

    magnet_cells: Cells = 64
    core_cells: Cells = 64
    loop_segments: int = 24

    def refined(self, factor: int = 2) -> Mesh:
        """Every division ``factor`` times finer (cell counts x factor³, segments x factor)."""

        def finer(c: Cells) -> Cells:
            if isinstance(c, tuple):
                return (c[0] * factor, c[1] * factor, c[2] * factor)
            return c * factor**3

        return replace(
            self,
            magnet_cells=finer(self.magnet_cells),
            core_cells=finer(self.core_cells),
            loop_segments=self.loop_segments * factor,
        )


# ---------------------------------------------------------------- moments


def coil_current_from_moment(moment: Any, geom: CoilGeometry, iterations: int = 40) -> Any:
    """Current i [A] with ``N S i + M_r V tanh(i/i_ref) = moment`` (the inverse of the coil law).

    The law is odd and strictly increasing, concave for i > 0.  Newton's
    method on |m| from ``max(|m| / (N S + M_r V / i_ref), (|m| - M_r V) / (N S))``,
    a lower bound of the root, increases monotonically to the root (tangents
    of a concave function lie above it); ``iterations`` unrolled steps
    (numpy or CasADi alike) reach machine precision over the whole range.
    """
    a = geom.solenoid_per_current
    b = geom.core_saturation_moment
    c = geom.core_current_scale
    if b == 0.0:
        return moment / a
    sign = v.where(moment < 0, -1.0, 1.0)
    m = sign * moment
    i = v.fmax(m / (a + b / c), (m - b) / a)
    for _ in range(iterations):
        t = v.tanh(i / c)
        i = i - (a * i + b * t - m) / (a + (b / c) * (1.0 - t * t))
    return sign * i


def part_moments(geom: Geometry, moment: Any) -> list[Any]:
    """Signed moments [A·m²] of the parts of an element whose total moment is ``moment``.

    Magnet: ``[m]``.  Coil: ``[N S i, m - N S i]`` (solenoid, core) with the
    current ``i`` from :func:`coil_current_from_moment`.
    """
    if isinstance(geom, MagnetGeometry):
        return [moment]
    solenoid = geom.solenoid_per_current * coil_current_from_moment(moment, geom)
    return [solenoid, moment - solenoid]


# ---------------------------------------------------------------- poses


def _atan2(y: Any, x: Any) -> Any:
    return ca.atan2(y, x) if (v.is_symbolic(x) or v.is_symbolic(y)) else np.arctan2(y, x)


def _fabs(x: Any) -> Any:
    return ca.fabs(x) if v.is_symbolic(x) else np.abs(x)


def _unit(x: v.Vec) -> v.Vec:
    n = v.sqrt(v.dot(x, x))
    return v.scale(1.0 / v.fmax(n, 1e-300), x)


def _select(cond: Any, a: v.Vec, b: v.Vec) -> v.Vec:
    if v.is_symbolic(cond) or v.is_symbolic(a) or v.is_symbolic(b):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def canonical_pose(r: v.Vec, ua: v.Vec, ub: v.Vec) -> dict[str, Any]:
    """Reduced pose of ``b`` seen from ``a`` (numpy ``(3, n)`` arrays or CasADi 3-vectors).

    ``r = p_b - p_a`` [m], ``ua``, ``ub`` unit axes.  Returns ``d`` [m],
    ``theta`` [rad], ``u_rho``, ``u_phi`` [1], the local frame ``e_rho``,
    ``e_phi``, ``e_z`` (``a``'s axis, flipped so that ``r·e_z >= 0``) and the
    signs ``sign_a``, ``sign_b`` (-1 where an axis was flipped) that multiply
    the part moments.  On ``a``'s axis (``rho = 0``) ``e_rho`` is any
    perpendicular (``b``'s tilt direction, else a fixed one): by symmetry the
    physics does not depend on it there.
    """
    sign_a = v.where(v.dot(r, ua) < 0, -1.0, 1.0)
    ez = v.scale(sign_a, ua)
    sign_b = v.where(v.dot(ub, ez) < 0, -1.0, 1.0)
    ubc = v.scale(sign_b, ub)
    z = v.dot(r, ez)
    rho_vec = v.add(r, v.scale(-z, ez))
    rho = v.sqrt(v.dot(rho_vec, rho_vec))
    d = v.sqrt(v.dot(r, r))
    tilt = v.add(ubc, v.scale(-v.dot(ubc, ez), ez))
    tilt_n = v.sqrt(v.dot(tilt, tilt))
    ex = v.stack(1.0 + 0.0 * z, 0.0 * z, 0.0 * z)
    ey = v.stack(0.0 * z, 1.0 + 0.0 * z, 0.0 * z)
    fixed = _unit(_select(_fabs(ez[0]) < 0.9, v.cross(ez, ex), v.cross(ez, ey)))
    tiny = 1e-12 * v.fmax(d, 1e-300)
    e_rho = _select(rho > tiny, _unit(rho_vec), _select(tilt_n > 1e-12, _unit(tilt), fixed))
    e_phi = v.cross(ez, e_rho)
    return {
        "d": d,
        "theta": _atan2(rho, z),
        "u_rho": v.dot(ubc, e_rho),
        "u_phi": v.dot(ubc, e_phi),
        "e_rho": e_rho,
        "e_phi": e_phi,
        "e_z": ez,
        "sign_a": sign_a,
        "sign_b": sign_b,
    }


def local_geometry(q: Any) -> tuple[v.Vec, v.Vec]:
    """Offset ``r`` [m] and unit axis of ``b`` in the local frame for poses ``q = (d, theta, u_rho, u_phi)``.

    numpy: ``q`` of shape ``(4, n)`` gives ``(3, n)`` arrays; CasADi: a 4-vector.
    ``u_z = sqrt(1 - u_rho² - u_phi²)`` (>= 0); a tilt vector longer than 1 is
    normalised (such poses lie outside any explored region).
    """
    d, theta, ur, up = q[0], q[1], q[2], q[3]
    r = v.stack(d * _sin(theta), 0.0 * d, d * _cos(theta))
    p2 = ur * ur + up * up
    scale = 1.0 / v.sqrt(v.fmax(p2, 1.0))
    uz = v.sqrt(v.fmax(1.0 - p2, 0.0))
    return r, v.stack(ur * scale, up * scale, uz)


def _sin(x: Any) -> Any:
    return ca.sin(x) if v.is_symbolic(x) else np.sin(x)


def _cos(x: Any) -> Any:
    return ca.cos(x) if v.is_symbolic(x) else np.cos(x)


def dipole_terms_local(q: Any) -> tuple[v.Vec, v.Vec]:
    """Dipole force [N] and torque [N·m] on ``b`` for unit moments (1 A·m²) along both axes, local frame."""
    r, ub = local_geometry(q)
    ez = v.stack(0.0 * r[0], 0.0 * r[0], 1.0 + 0.0 * r[0])
    return dipole_force(ez, ub, r), dipole_torque(ez, ub, r)


# ---------------------------------------------------------------- magpylib


def _source_parts(geom: Geometry) -> list[Any]:
    """magpylib objects of the element's parts at the origin, axis +z, each of moment 1 A·m²."""
    if isinstance(geom, MagnetGeometry):
        return [
            magpy.magnet.Cylinder(
                dimension=(geom.diameter, geom.height), magnetization=(0, 0, 1.0 / geom.volume)
            )
        ]
    return [_loops(geom), _core(geom)]


def _loops(geom: CoilGeometry) -> Any:
    n = geom.loops
    dw = geom.winding_diameter
    current = 1.0 / (n * math.pi * (0.5 * dw) ** 2)
    zs = (np.arange(n) + 0.5) * geom.length / n - 0.5 * geom.length
    return magpy.Collection(
        [magpy.current.Circle(diameter=dw, current=current, position=(0, 0, z)) for z in zs]
    )


def _core(geom: CoilGeometry) -> Any:
    vol = math.pi * (0.5 * geom.core_diameter) ** 2 * geom.core_length
    return magpy.magnet.Cylinder(
        dimension=(geom.core_diameter, geom.core_length), magnetization=(0, 0, 1.0 / vol)
    )


def _target_parts(geom: Geometry, mesh: Mesh) -> tuple[list[Any], dict[Any, Any]]:
    parts = _source_parts(geom)
    if isinstance(geom, MagnetGeometry):
        return parts, {parts[0]: mesh.magnet_cells}
    return parts, {parts[0]: mesh.loop_segments, parts[1]: mesh.core_cells}


def _rotations(ub: np.ndarray) -> Rotation:
    """Rotations taking +z to the unit vectors ``ub`` (3, n)."""
    axis = np.stack([-ub[1], ub[0], np.zeros_like(ub[0])])
    s = np.linalg.norm(axis, axis=0)
    angle = np.arctan2(s, ub[2])
    rotvec = np.where(s > 1e-15, axis * (angle / np.where(s > 1e-15, s, 1.0)), 0.0)
    return Rotation.from_rotvec(rotvec.T)


def pair_terms(
    source: Geometry, target: Geometry, q: np.ndarray, mesh: Mesh, eps: float = FD_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """Finite-size force [N] and torque [N·m] on ``target`` from ``source``, unit-moment terms.

    ``q``: poses ``(4, n)`` (:func:`canonical_pose` coordinates).  Returns
    ``F``, ``T`` of shape ``(n, n_source_parts, n_target_parts, 3)`` in the
    local frame; the torque is about the target's centre.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[0] != 4:
        raise ValueError(f"poses must have shape (4, n), got {q.shape}")
    n = q.shape[1]
    ns, nt = len(source.parts), len(target.parts)
    F = np.empty((n, ns, nt, 3))
    T = np.empty((n, ns, nt, 3))
    sources = _source_parts(source)
    for lo in range(0, n, BATCH):
        hi = min(n, lo + BATCH)
        r, ub = local_geometry(q[:, lo:hi])
        targets, meshing = _target_parts(target, mesh)
        rot = _rotations(ub)
        pos = r.T
        if hi - lo == 1:  # a path of length one: keep magpylib's shapes uniform
            pos = np.repeat(pos, 2, axis=0)
            rot = Rotation.concatenate([rot, rot])
        for t in targets:
            t.position = pos
            t.orientation = rot
        f, tau = magpy.getFT(sources, targets, eps=eps, squeeze=False, meshing=meshing)
        F[lo:hi] = np.moveaxis(f, 1, 0)[: hi - lo]
        T[lo:hi] = np.moveaxis(tau, 1, 0)[: hi - lo]
    return F, T


def pair_force_torque(
    source: Geometry,
    target: Geometry,
    moment_source: Any,
    moment_target: Any,
    q: np.ndarray,
    mesh: Mesh,
) -> tuple[np.ndarray, np.ndarray]:
    """Force [N] and torque [N·m] on ``target`` in the local frame, for element moments [A·m²].

    ``q`` (4, n); moments scalars or arrays (n,).  Shapes ``(n, 3)``.
    """
    F, T = pair_terms(source, target, q, mesh)
    sa = np.array(part_moments(source, np.asarray(moment_source, dtype=float)), dtype=float)
    sb = np.array(part_moments(target, np.asarray(moment_target, dtype=float)), dtype=float)
    sa = np.broadcast_to(sa.reshape(len(source.parts), -1), (len(source.parts), F.shape[0]))
    sb = np.broadcast_to(sb.reshape(len(target.parts), -1), (len(target.parts), F.shape[0]))
    w = np.einsum("jn,kn->njk", sa, sb)
    return np.einsum("njk,njkc->nc", w, F), np.einsum("njk,njkc->nc", w, T)


def mesh_error(
    source: Geometry, target: Geometry, q: np.ndarray, mesh: Mesh, factor: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Estimated mesh error of the unit-moment terms at poses ``q`` (4, n): ``(force, torque)``.

    Twice the change under a ``factor``-times finer mesh, per pose, as the
    largest over the terms of ``|ΔF_jk| / |F_jk|`` and of
    ``|Δτ_jk| / (|F_jk| d)`` (torque on the lever-arm scale).
    """
    F0, T0 = pair_terms(source, target, q, mesh)
    F1, T1 = pair_terms(source, target, q, mesh.refined(factor))
    scale = np.linalg.norm(F1, axis=-1)
    d = np.asarray(q, dtype=float)[0][:, None, None]
    ef = 2.0 * np.linalg.norm(F0 - F1, axis=-1) / scale
    et = 2.0 * np.linalg.norm(T0 - T1, axis=-1) / (scale * d)
    return ef.reshape(ef.shape[0], -1).max(axis=1), et.reshape(et.shape[0], -1).max(axis=1)


def _outline(geom: Geometry) -> tuple[float, float]:
    """(radius, half-height) [m] of the solid cylinder an element occupies (coil: winding and core)."""
    if isinstance(geom, MagnetGeometry):
        return 0.5 * geom.diameter, 0.5 * geom.height
    return 0.5 * max(geom.winding_diameter, geom.core_diameter), 0.5 * max(geom.length, geom.core_length)


def _fibonacci(count: int) -> np.ndarray:
    """``count`` nearly uniform unit vectors (3, count) on the upper hemisphere."""
    k = np.arange(count) + 0.5
    z = 1.0 - k / count
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z])


def touching_distance(source: Geometry, target: Geometry, q: np.ndarray) -> np.ndarray:
    """Centre distance [m] at which the two bodies touch, along the direction and tilt of poses ``q`` (4, n).

    ``d`` in ``q`` is ignored.  The bodies (solid cylinders; a coil is the
    cylinder enclosing winding and core) touch when the offset reaches the
    boundary of the Minkowski sum ``K = A + (-B)``; along the unit direction
    ``e`` that distance is ``min h_K(u)`` over the plane ``u·e = 1``, with the
    support function ``h_K = h_A + h_B`` of the two cylinders (each
    ``h(u) = H |u·a| + R |u - (u·a) a|``).  The problem is convex; it is
    solved by a direct search: candidates on the hemisphere (with both axes,
    where ``h`` has its kinks), then ``ROUNDS`` rounds of a turning 9 x 9
    pattern on the plane whose step halves when no point improves, and a
    golden-section search along the two ridges of ``h`` (``u ⟂ a``,
    ``u ⟂ b``, side contacts), where a pattern search can stall; checked
    against a multistart Nelder-Mead minimisation to 1e-8 relative.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[1]
    r, ub = local_geometry(np.vstack([np.ones(n), q[1:]]))
    e = r  # (3, n) unit directions; a = +z
    ra, ha = _outline(source)
    rb, hb = _outline(target)

    def h(
        x: np.ndarray, y: np.ndarray, e: np.ndarray, ub: np.ndarray, t1: np.ndarray, t2: np.ndarray
    ) -> np.ndarray:
        """h_K(e + x t1 + y t2) for plane coordinates x, y (n, m); a = +z, b = ub."""
        u = [e[i][:, None] + x * t1[i][:, None] + y * t2[i][:, None] for i in range(3)]
        uu = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
        ua = u[2]
        ubv = u[0] * ub[0][:, None] + u[1] * ub[1][:, None] + u[2] * ub[2][:, None]
        return (
            ha * np.abs(ua)
            + ra * np.sqrt(np.maximum(uu - ua * ua, 0.0))
            + hb * np.abs(ubv)
            + rb * np.sqrt(np.maximum(uu - ubv * ubv, 0.0))
        )

    helper = np.where(np.abs(e[0]) < 0.9, np.array([[1.0], [0.0], [0.0]]), np.array([[0.0], [1.0], [0.0]]))
    t1 = np.cross(e, helper, axis=0)
    t1 /= np.linalg.norm(t1, axis=0)
    t2 = np.cross(e, t1, axis=0)
    fib = _fibonacci(240)
    za = np.zeros(n)
    cand = [np.broadcast_to(fib[i][None, :], (n, fib.shape[1])) for i in range(3)]
    for extra in ((za, za, za + 1.0), (ub[0], ub[1], ub[2])):
        for i in range(3):
            cand[i] = np.concatenate([cand[i], extra[i][:, None]], axis=1)
    dot = cand[0] * e[0][:, None] + cand[1] * e[1][:, None] + cand[2] * e[2][:, None]
    flip = np.where(dot < 0, -1.0, 1.0)
    dot = np.maximum(np.abs(dot), 1e-6)
    x = flip * (cand[0] * t1[0][:, None] + cand[1] * t1[1][:, None] + cand[2] * t1[2][:, None]) / dot
    y = flip * (cand[0] * t2[0][:, None] + cand[1] * t2[1][:, None] + cand[2] * t2[2][:, None]) / dot
    val = h(x, y, e, ub, t1, t2)
    k = np.argmin(val, axis=1)
    rows = np.arange(n)
    bx, by, best = x[rows, k], y[rows, k], val[rows, k]
    step = 0.25 * (1.0 + np.hypot(bx, by))
    ox, oy = (g.ravel() / 4.0 for g in np.meshgrid(np.arange(-4, 5), np.arange(-4, 5), indexing="ij"))
    centre = ox.size // 2
    for j in range(ROUNDS):
        # the pattern turns by the golden angle every round, so that it cannot stall on a ridge
        cj, sj = math.cos(2.39996323 * j), math.sin(2.39996323 * j)
        tx = bx[:, None] + step[:, None] * (cj * ox - sj * oy)[None]
        ty = by[:, None] + step[:, None] * (sj * ox + cj * oy)[None]
        val = h(tx, ty, e, ub, t1, t2)
        k = np.argmin(val, axis=1)
        better = val[rows, k] < best
        bx = np.where(better, tx[rows, k], bx)
        by = np.where(better, ty[rows, k], by)
        best = np.minimum(best, val[rows, k])
        step = np.where(better & (k != centre), step, 0.5 * step)
    # h has ridges where u ⟂ a and u ⟂ b (side contact); on each ridge the problem is a
    # convex one-dimensional one: golden-section search along the line {u·e = 1, u·w = 0}
    # (both ridges of all rays at once)
    w = np.concatenate([np.stack([za, za, za + 1.0]), ub], axis=1)  # (3, 2n)
    e2, t1b, t2b = (np.concatenate([x, x], axis=1) for x in (e, t1, t2))
    c = np.sum(e2 * w, axis=0)
    ok = np.abs(c) < 1.0 - 1e-9
    u0 = (e2 - c * w) / np.where(ok, 1.0 - c * c, 1.0)  # u0·e = 1, u0·w = 0
    dvec = np.cross(e2, w, axis=0)
    dvec /= np.maximum(np.linalg.norm(dvec, axis=0), 1e-300)
    px0, py0 = np.sum((u0 - e2) * t1b, axis=0), np.sum((u0 - e2) * t2b, axis=0)
    dx, dy = np.sum(dvec * t1b, axis=0), np.sum(dvec * t2b, axis=0)
    ub2 = np.concatenate([ub, ub], axis=1)

    def line(sv: np.ndarray) -> np.ndarray:
        return h((px0 + sv * dx)[:, None], (py0 + sv * dy)[:, None], e2, ub2, t1b, t2b)[:, 0]

    lo_s, hi_s = np.full(2 * n, -1e3), np.full(2 * n, 1e3)
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    s1, s2 = hi_s - g * (hi_s - lo_s), lo_s + g * (hi_s - lo_s)
    f1, f2 = line(s1), line(s2)
    for _ in range(GOLDEN):
        left = f1 < f2
        hi_s = np.where(left, s2, hi_s)
        lo_s = np.where(left, lo_s, s1)
        s_new = np.where(left, hi_s - g * (hi_s - lo_s), lo_s + g * (hi_s - lo_s))
        f_new = line(s_new)
        s1, s2, f1, f2 = (
            np.where(left, s_new, s2),
            np.where(left, s1, s_new),
            np.where(left, f_new, f2),
            np.where(left, f1, f_new),
        )
    ridge = np.where(ok, np.minimum(f1, f2), np.inf)
    return np.minimum(best, np.minimum(ridge[:n], ridge[n:]))


def overlap(source: Geometry, target: Geometry, q: np.ndarray) -> np.ndarray:
    """Whether the bodies interpenetrate at poses ``q`` (4, n): ``d`` below the touching distance."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return q[0] < touching_distance(source, target, q) * (1.0 - 1e-9)


def admissible(source: Geometry, target: Geometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses moved out of interpenetration along the line of centres: ``(q_eff, overlapping)``.

    Where ``d`` is below the touching distance (the scene's contact model
    admits poses the real bodies cannot reach) the exact law is evaluated
    at the touching pose, ``d_eff = max(d, d_touch)``: the finite force and
    torque stay bounded and continuous, and equal the force at contact.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float)).copy()
    dt = touching_distance(source, target, q)
    over = q[0] < dt
    q[0] = np.maximum(q[0], dt)
    return q, over
