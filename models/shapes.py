"""Contact between the elements' real shapes: solid cylinders (docs/physics.md, "Objects, table and contact").

The support functions are backend-neutral (:mod:`cosim_models.vec`); the signed distance and
the contact are CasADi SX expressions (:func:`distance_function` evaluates them on numbers).  Units: lengths [m], velocities [m/s], forces [N], torques [N·m].

A cylinder of radius R and half-height H about its centre, axis ``a`` (unit), has the support
function ``h(u) = H |u·a| + R |u − (u·a) a|``.  For two convex bodies A and B with centres
``p_A``, ``p_B`` and ``r = p_B − p_A`` the signed distance is (separating-axis theorem; the
Minkowski difference ``K = A − B`` has ``h_K = h_A + h_B`` for bodies symmetric about their
centres)::

    sd = max over unit n of  g(n) = n·r − h_A(n) − h_B(n)

positive: the clearance; negative: minus the penetration depth (the smallest translation that
separates the bodies).  The maximiser ``n`` is the contact normal (from A to B), and the
support points ``p_A + ∇h_A(n)`` and ``p_B − ∇h_B(n)`` are the touching points; their midpoint
is the contact point.  By the envelope theorem ``∂sd/∂r = n``, so a force ``k (−sd) n`` is the
gradient of ``½ k sd²``: conservative for translations.

Smoothness for the integrators: the kinks of ``|x|`` in ``h`` are rounded to
``(√(x² + ε²) − ε) / (√(1 + ε²) − ε)`` (exact on the faces and the mantle, the rim rounded on
the scale ε of the direction), and the maximisation is a fixed number of projected gradient
Newton steps from the line of centres, unrolled, so ``sd`` is a smooth function of the pose
(CasADi: the maximisation needs the Hessian of ``g``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from . import vec as v

SMOOTHING = 0.005
"""ε of the rounded kinks [1]: the rim of a cylinder is rounded; the signed distance is exact
for face and mantle contacts and at most about 1.5 ε (R + H) too large at the rim."""

ITERATIONS = 12
"""Newton steps of the maximisation (unrolled)."""

STEP_FRACTIONS = (1.0, 0.5, 0.25, 0.125, 0.0625)
"""Fractions of the Newton step tried at every iteration (the best one is taken)."""


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder: ``radius`` R [m] and ``half_height`` H [m] (half its length along the axis)."""

    radius: float
    half_height: float


def _soft_abs(x: Any, eps: float) -> tuple[Any, Any]:
    """Rounded |x| for |x| ≤ 1, exact at 0 and ±1, and its derivative."""
    s = v.sqrt(x * x + eps * eps)
    norm = (1.0 + eps * eps) ** 0.5 - eps
    return (s - eps) / norm, x / (s * norm)


def support(n: v.Vec, axis: v.Vec, body: Cylinder, eps: float = SMOOTHING) -> tuple[Any, v.Vec]:
    """The rounded support function h(n) [m] of ``body`` for a unit direction ``n`` and its
    gradient (the support point relative to the centre) [m]."""
    na = v.dot(n, axis)
    radial = v.add(n, v.scale(-na, axis))
    rr = v.sqrt(v.dot(radial, radial) + 1e-300)
    fa, da = _soft_abs(na, eps)
    fr, dr = _soft_abs(rr, eps)
    h = body.half_height * fa + body.radius * fr
    grad = v.add(v.scale(body.half_height * da, axis), v.scale(body.radius * dr / rr, radial))
    return h, grad


def signed_distance(
    r: Any,
    axis_a: Any,
    axis_b: Any,
    body_a: Cylinder,
    body_b: Cylinder,
    iterations: int = ITERATIONS,
    eps: float = SMOOTHING,
) -> tuple[Any, Any, Any]:
    """``(sd [m], n [1], c [m])``: signed distance, unit normal from A to B and the contact point
    relative to A's centre, for ``r = p_B − p_A`` [m] and the bodies' unit axes (CasADi SX).

    Newton's method for the maximum of ``g`` on the unit sphere, from ``n = r/|r|``: each step
    maximises the quadratic model of ``g`` in the tangent plane (two coordinates), with the
    Hessian shifted to be negative definite (``μ = max(λ_max, 0) + 0.05 L``, ``L = |r| + R_A +
    H_A + R_B + H_B``), the step capped at 0.5 rad and backtracked (the best of
    :data:`STEP_FRACTIONS` of it, or no step).  ``iterations`` steps, unrolled.
    When the bodies interpenetrate ``g`` may have several maxima; the one reached from the line
    of centres is taken (exact for coaxial, side-by-side and face contacts).
    """
    length = ca.norm_2(r) + body_a.radius + body_a.half_height + body_b.radius + body_b.half_height

    def g_of(n: Any) -> Any:
        ha, _ = support(n, axis_a, body_a, eps)
        hb, _ = support(n, axis_b, body_b, eps)
        return ca.dot(n, r) - ha - hb

    n = r / ca.norm_2(r)
    x = ca.SX.sym("x", 2)
    zero = ca.DM.zeros(2)
    for _ in range(iterations):
        helper = ca.if_else(ca.fabs(n[0]) < 0.9, ca.DM([1.0, 0.0, 0.0]), ca.DM([0.0, 1.0, 0.0]))
        t1 = ca.cross(n, helper)
        t1 = t1 / ca.norm_2(t1)
        t2 = ca.cross(n, t1)
        m = n + x[0] * t1 + x[1] * t2
        hess, grad = ca.hessian(g_of(m / ca.norm_2(m)), x)
        hess, grad = ca.substitute(hess, x, zero), ca.substitute(grad, x, zero)
        trace = hess[0, 0] + hess[1, 1]
        det = hess[0, 0] * hess[1, 1] - hess[0, 1] ** 2
        lam_max = 0.5 * trace + ca.sqrt(ca.fmax(0.25 * trace * trace - det, 0.0))
        mu = ca.fmax(lam_max, 0.0) + 0.05 * length
        step = ca.solve(mu * ca.DM.eye(2) - hess, grad)
        step = step * ca.fmin(1.0, 0.5 / (ca.norm_2(step) + 1e-300))
        # backtracking, unrolled: the best of the step fractions (and staying put)
        best, best_g = n, g_of(n)
        for frac in STEP_FRACTIONS:
            trial = n + frac * (step[0] * t1 + step[1] * t2)
            trial = trial / ca.norm_2(trial)
            g_trial = g_of(trial)
            better = g_trial > best_g
            best = ca.if_else(better, trial, best)
            best_g = ca.if_else(better, g_trial, best_g)
        n = best
    ha, ga = support(n, axis_a, body_a, eps)
    hb, gb = support(n, axis_b, body_b, eps)
    sd = ca.dot(n, r) - ha - hb
    contact = 0.5 * (ga + r - gb)  # midpoint of the two support points
    return sd, n, contact


def distance_function(body_a: Cylinder, body_b: Cylinder) -> ca.Function:
    """``(r, axis_a, axis_b) -> (sd, n, c)`` of :func:`signed_distance` as a CasADi function
    (numpy callers: tests, post-processing)."""
    r, a, b = ca.SX.sym("r", 3), ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    return ca.Function("signed_distance", [r, a, b], list(signed_distance(r, a, b, body_a, body_b)))


def shape_contact(
    r: v.Vec,
    dv: v.Vec,
    axis_a: v.Vec,
    axis_b: v.Vec,
    body_a: Cylinder,
    body_b: Cylinder,
    stiffness: Any,
    damping: Any,
) -> tuple[v.Vec, v.Vec, v.Vec, Any]:
    """Contact force on B [N], torque on A and on B about their centres [N·m], and ``sd`` [m].

    ``r = p_B − p_A`` [m], ``dv = v_B − v_A`` [m/s].  With penetration ``δ = −sd`` and its
    rate ``δ' = −n·dv``: ``F_n = max(0, k δ + c δ')`` for δ > 0 (the sphere law's clamped
    Kelvin-Voigt, on the real shapes), acting along ``n`` on B and opposite on A, at the
    contact point, so both bodies also feel a torque; the two torques and forces balance
    about any point (angular momentum is conserved).
    """
    sd, n, c = signed_distance(r, axis_a, axis_b, body_a, body_b)
    depth = -sd
    rate = -v.dot(n, dv)
    magnitude = v.where(depth > 0, v.fmax(stiffness * depth + damping * rate, 0.0), 0.0)
    force_b = v.scale(magnitude, n)
    torque_a = v.cross(c, v.scale(-1.0, force_b))
    torque_b = v.cross(v.add(c, v.scale(-1.0, r)), force_b)
    return force_b, torque_a, torque_b, sd
