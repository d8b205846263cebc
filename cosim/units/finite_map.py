"""Precomputed finite-size force/torque maps for the map-mode magnetics unit (docs/magnetics.md).

A map covers one source-target pair of elements over a box of relative
poses (the poses a scene explores, :func:`explored_box`) in the coordinates
``(c, theta, u_rho, u_phi)`` of :func:`cosim_models.finite.canonical_pose`
with the centre distance ``d`` replaced by the clearance ``c = d - d_touch``
(:func:`cosim_models.finite.touching_distance`; poses where the real bodies
would interpenetrate count as contact, ``c = 0``).  It stores, on a grid,
the finite-minus-dipole residual of every unit-moment term (scaled by d⁴ for
forces and d³ for torques: O(1) numbers), and is evaluated as the exact
dipole term plus the interpolated residual.  Interpolants are CasADi
functions (a tensor-product cubic B-spline by default), so a map can live
inside a CasADi function, an FMU or an optimal-control problem.

The interpolation error is measured against the direct computation
(:func:`map_errors`) on random poses of the box that are not grid points and
stated on the map (:attr:`PairMap.force_error`, :attr:`PairMap.torque_error`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import finite as fin
from cosim_models.magnetics import K_DIPOLE
from scipy.interpolate import make_interp_spline

from cosim.errors import CosimError

COORDS = ("c", "theta", "u_rho", "u_phi")
"""Map coordinates: clearance [m], polar angle [rad], tilt components [1]."""


@dataclass(frozen=True)
class MapBox:
    """A box in map coordinates (:data:`COORDS`) and its grid sizes.

    The first coordinate is the clearance ``c = d - d_touch`` [m] (centre
    distance beyond the touching distance, >= 0), spaced quadratically
    (finer near contact); the others uniformly.
    """

    lo: tuple[float, float, float, float]
    hi: tuple[float, float, float, float]
    n: tuple[int, int, int, int] = (12, 8, 6, 6)
    n_touch: tuple[int, int, int] = (24, 16, 16)
    """Grid of the touching-distance map over the three angular coordinates (cheap, and its
    kinks, where the contact switches between faces, edges and sides, need the resolution)."""

    def grid(self) -> list[np.ndarray]:
        s = np.linspace(0.0, 1.0, self.n[0])
        c = self.lo[0] + (self.hi[0] - self.lo[0]) * s**2
        return [c] + [np.linspace(self.lo[k], self.hi[k], self.n[k]) for k in (1, 2, 3)]

    def touch_grid(self) -> list[np.ndarray]:
        return [np.linspace(self.lo[k], self.hi[k], m) for k, m in zip((1, 2, 3), self.n_touch, strict=True)]

    def sample(self, count: int, seed: int) -> np.ndarray:
        """``count`` random points (4, count) in the box (clearance denser near contact, as the grid)."""
        rng = np.random.default_rng(seed)
        u = rng.random((4, count))
        u[0] = u[0] ** 2
        lo, hi = np.asarray(self.lo)[:, None], np.asarray(self.hi)[:, None]
        return lo + (hi - lo) * u

    def contains(self, qc: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Whether map coordinates ``qc`` (4, n) lie in the box (clearance 0 counts as inside at the lower end)."""
        lo, hi = np.asarray(self.lo)[:, None], np.asarray(self.hi)[:, None]
        qc = np.asarray(qc, dtype=float).copy()
        qc[0] = np.maximum(qc[0], lo[0, 0]) if lo[0, 0] == 0.0 else qc[0]
        return np.all((qc >= lo - tol) & (qc <= hi + tol), axis=0)


def clearance_coordinates(source: fin.Geometry, target: fin.Geometry, q: np.ndarray) -> np.ndarray:
    """Map coordinates (4, n) of physical poses ``q`` (4, n): ``d`` replaced by ``max(d - d_touch, 0)``."""
    q = np.atleast_2d(np.asarray(q, dtype=float)).copy()
    q[0] = np.maximum(q[0] - fin.touching_distance(source, target, q), 0.0)
    return q


def physical_poses(source: fin.Geometry, target: fin.Geometry, qc: np.ndarray) -> np.ndarray:
    """Physical poses (4, n) of map coordinates ``qc``: ``d = d_touch + c``."""
    q = np.atleast_2d(np.asarray(qc, dtype=float)).copy()
    q[0] = fin.touching_distance(source, target, q) + q[0]
    return q


def explored_box(
    qc: np.ndarray,
    n: tuple[int, int, int, int] = (12, 8, 6, 6),
    margin: tuple[float, float, float, float] = (0.15, 0.15, 0.15, 0.15),
    n_touch: tuple[int, int, int] = (24, 16, 16),
) -> MapBox:
    """The box around explored map coordinates ``qc`` (4, m), widened by ``margin``.

    ``margin``: relative for the clearance (fraction of its largest value;
    the box starts at contact, c = 0, if the run came within that margin),
    absolute for the angle [rad] and the tilt components [1]; the angle is
    kept in [0, π/2] and the tilt components in [-1, 1].
    """
    qc = np.asarray(qc, dtype=float)
    lo = qc.min(axis=1)
    hi = qc.max(axis=1)
    c_hi = hi[0] * (1 + margin[0])
    c_lo = lo[0] - margin[0] * hi[0]
    box_lo = [c_lo if c_lo > 0 else 0.0, max(0.0, lo[1] - margin[1])]
    box_hi = [c_hi, min(0.5 * math.pi, hi[1] + margin[1])]
    for k in (2, 3):
        box_lo.append(max(-1.0, lo[k] - margin[k]))
        box_hi.append(min(1.0, hi[k] + margin[k]))
    lo4 = (float(box_lo[0]), float(box_lo[1]), float(box_lo[2]), float(box_lo[3]))
    hi4 = (float(box_hi[0]), float(box_hi[1]), float(box_hi[2]), float(box_hi[3]))
    return MapBox(lo4, hi4, n, n_touch)


@dataclass
class PairMap:
    """Force/torque map of one source-target pair over a :class:`MapBox`.

    ``function``: CasADi function ``(c, theta, u_rho, u_phi) -> residual
    (6 n_s n_t)``, the finite-minus-dipole unit-moment terms at the pose
    ``d = d_touch + c``, ordered ``[(j, k, [F·d⁴/K, τ·d³/K])]`` (K = μ0/4π);
    ``touch``: CasADi function ``(theta, u_rho, u_phi) -> d_touch`` [m].
    ``force_error``, ``torque_error``: stated interpolation error (relative,
    per term: ``|ΔF|/|F|`` and ``|Δτ|/(|F| d)``), the largest error on
    ``validation["points"]`` random poses times ``validation["safety"]``.
    """

    source: fin.Geometry
    target: fin.Geometry
    box: MapBox
    mesh: fin.Mesh
    kind: str
    function: ca.Function
    touch: ca.Function
    force_error: float = float("nan")
    torque_error: float = float("nan")
    validation: dict[str, float] = field(default_factory=dict)

    @property
    def n_terms(self) -> tuple[int, int]:
        return len(self.source.parts), len(self.target.parts)

    def terms(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Force [N] and torque [N·m] terms (n, n_s, n_t, 3) at physical poses ``q`` (4, n), local frame.

        Numerically the same as the map-mode unit: interpolated touching
        distance, clamped coordinates, residual added to the exact dipole.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[1]
        lo, hi = np.asarray(self.box.lo)[:, None], np.asarray(self.box.hi)[:, None]
        angles = np.clip(q[1:], lo[1:], hi[1:])
        dt = self.touch.map(n)(angles).full().ravel()
        c = np.maximum(q[0] - dt, 0.0)
        d_eff = dt + c
        qc = np.vstack([np.clip(c, lo[0], hi[0]), angles])
        g = self.function.map(n)(qc).full().T.reshape(n, *self.n_terms, 6)
        q_eff = np.vstack([d_eff, q[1:]])
        fd, td = fin.dipole_terms_local(q_eff)
        d = d_eff[:, None, None, None]
        F = fd.T[:, None, None, :] + K_DIPOLE * g[..., :3] / d**4
        T = td.T[:, None, None, :] + K_DIPOLE * g[..., 3:] / d**3
        return F, T

    def describe(self) -> dict[str, Any]:
        return {
            "coordinates": list(COORDS),
            "box_lo": list(self.box.lo),
            "box_hi": list(self.box.hi),
            "grid": list(self.box.n),
            "touch_grid": list(self.box.n_touch),
            "kind": self.kind,
            "mesh": vars(self.mesh),
            "force_error": self.force_error,
            "torque_error": self.torque_error,
            **{f"validation_{k}": val for k, val in self.validation.items()},
        }


def _residual_values(source: fin.Geometry, target: fin.Geometry, q: np.ndarray, mesh: fin.Mesh) -> np.ndarray:
    """Finite-minus-dipole residual of the unit-moment terms at poses q (4, n): (n, n_s, n_t, 6)."""
    F, T = fin.pair_terms(source, target, q, mesh)
    fd, td = fin.dipole_terms_local(q)
    d = q[0][:, None, None, None]
    gf = (F - fd.T[:, None, None, :]) * d**4 / K_DIPOLE
    gt = (T - td.T[:, None, None, :]) * d**3 / K_DIPOLE
    return np.concatenate([gf, gt], axis=-1)


def _interpolant(grid: list[np.ndarray], values: np.ndarray, kind: str, name: str) -> ca.Function:
    """A CasADi function ``q -> values`` interpolating ``values`` (n_0, ..., n_k, m) on ``grid``.

    ``bspline``: the tensor-product cubic spline through the data
    (not-a-knot ends; coefficients by scipy, one axis at a time, evaluated by
    :meth:`casadi.Function.bspline`: an MX function, C², exact derivatives);
    ``linear``: CasADi's multilinear interpolant (C⁰).
    """
    m = values.shape[-1]
    if kind == "linear":
        flat = np.moveaxis(values, -1, 0).ravel(order="F")
        return ca.interpolant(name, "linear", [g.tolist() for g in grid], flat.tolist())
    if kind != "bspline":
        raise CosimError(f"unknown map kind '{kind}' (expected bspline, linear)")
    coeffs = values
    knots = []
    for axis, g in enumerate(grid):
        if len(g) < 4:
            raise CosimError(f"a cubic map needs at least 4 grid points per coordinate, got {len(g)}")
        spline = make_interp_spline(g, coeffs, k=3, axis=axis)
        coeffs = np.moveaxis(spline.c, 0, axis)
        knots.append(spline.t.tolist())
    flat = np.moveaxis(coeffs, -1, 0).ravel(order="F")
    return ca.Function.bspline(name, knots, flat.tolist(), [3] * len(grid), m, {})


def _table(values: np.ndarray, sizes: list[int]) -> np.ndarray:
    """(n_grid, ...) values on a grid flattened first-coordinate-fastest -> (n_0, ..., n_k, m)."""
    m = int(np.prod(values.shape[1:]))
    return values.reshape(*sizes[::-1], m).transpose(*range(len(sizes) - 1, -1, -1), len(sizes))


def _grid_points(grid: list[np.ndarray]) -> np.ndarray:
    mesh_grid = np.meshgrid(*grid, indexing="ij")
    return np.stack([g.ravel(order="F") for g in mesh_grid])  # first coordinate fastest


def direct_terms(
    source: fin.Geometry, target: fin.Geometry, q: np.ndarray, mesh: fin.Mesh
) -> tuple[np.ndarray, np.ndarray]:
    """The direct finite terms at physical poses ``q`` (4, n), overlapping poses moved to contact."""
    q_eff, _ = fin.admissible(source, target, q)
    return fin.pair_terms(source, target, q_eff, mesh)


def map_errors(pmap: PairMap, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interpolation error of the map against the direct finite computation at physical poses ``q`` (4, n).

    Per pose, the largest over the terms of ``|ΔF|/|F|`` and ``|Δτ|/(|F| d)``.
    """
    F, T = direct_terms(pmap.source, pmap.target, q, pmap.mesh)
    Fm, Tm = pmap.terms(q)
    scale = np.linalg.norm(F, axis=-1)
    d = np.asarray(q)[0][:, None, None]
    ef = np.linalg.norm(Fm - F, axis=-1) / scale
    et = np.linalg.norm(Tm - T, axis=-1) / (scale * d)
    return ef.reshape(len(ef), -1).max(axis=1), et.reshape(len(et), -1).max(axis=1)


def build_map(
    source: fin.Geometry,
    target: fin.Geometry,
    box: MapBox,
    mesh: fin.Mesh | None = None,
    kind: str = "bspline",
    validation_points: int = 200,
    safety: float = 1.5,
    seed: int = 0,
) -> PairMap:
    """Compute the map of a pair on the grid of ``box`` and state its interpolation error.

    ``kind``: ``bspline`` (C², for gradients in an OCP) or ``linear``.  The
    error is measured at ``validation_points`` random poses in the box (seed
    ``seed``), generically none of them a grid point, with the map evaluated
    exactly as the map-mode unit evaluates it.
    """
    mesh = mesh or fin.Mesh()
    grid = box.grid()
    qc = _grid_points(grid)
    q = physical_poses(source, target, qc)
    values = _residual_values(source, target, q, mesh)  # (n_grid, ns, nt, 6)
    function = _interpolant(grid, _table(values, [len(g) for g in grid]), kind, "finite_map")
    agrid = box.touch_grid()
    qa = _grid_points(agrid)
    dt = fin.touching_distance(source, target, np.vstack([np.ones(qa.shape[1]), qa]))
    touch = _interpolant(agrid, _table(dt[:, None], [len(g) for g in agrid]), kind, "touching_distance")
    pmap = PairMap(source, target, box, mesh, kind, function, touch)
    if validation_points:
        qv = physical_poses(source, target, box.sample(validation_points, seed))
        ef, et = map_errors(pmap, qv)
        pmap.validation = {
            "points": float(validation_points),
            "seed": float(seed),
            "safety": safety,
            "max_force_error": float(ef.max()),
            "rms_force_error": float(np.sqrt(np.mean(ef**2))),
            "max_torque_error": float(et.max()),
            "rms_torque_error": float(np.sqrt(np.mean(et**2))),
        }
        pmap.force_error = safety * float(ef.max())
        pmap.torque_error = safety * float(et.max())
    return pmap
