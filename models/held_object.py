"""A free rigid object held by fingertips (docs/physics.md, "Held object"; paper §VI, grasp stabilisation).

A sphere of mass ``m`` [kg] and radius ``R`` [m], free in translation (three degrees of
freedom; it does not rotate), under gravity, a force pulse and an external force ``force``
[N] (the magnetic force on the magnet it carries).  Its states are the centre position ``r``
[m], the velocity ``v`` [m/s] and a clock ``tau`` [s] (``tau' = 1``, ``tau(0) = 0``) that
times the pulse.

Each of the ``n`` fingertips is a sphere of radius ``tip_radius`` at the finger's tip node
(inputs ``contactK_position``, ``contactK_velocity``).  With ``d = r - p_K``, the normal
``n = d/|d|``, the penetration ``δ = R + r_tip - |d|`` and its rate ``δ'``:

* normal force (Kelvin-Voigt, never pulling, :func:`cosim_models.contact.contact_force`):
  ``F_n = max(0, k δ + c δ')`` for ``δ > 0``;
* regularised Coulomb friction on the relative sliding velocity ``v_t = (v - v_K) - ((v - v_K)·n) n``:
  ``F_t = -μ F_n v_t / sqrt(|v_t|² + v_s²)``.  Below the regularisation speed ``v_s`` the
  friction is viscous (slope ``μ F_n / v_s``), so a held object creeps at about
  ``v_s |F_tangential| / (μ F_n)``; ``v_s`` is stated with the results.

The palmar face, when the object may touch it, is a plane with the same law and the object's
radius alone (:func:`palm_force`).

The force on the object is ``Σ (F_n n + F_t) + m g + F_pulse + force``.  The contacts are an
algebraic block of their own (:func:`contact_function`: it depends directly on the fingertips'
positions, which a model-exchange FMU output may not), whose ``contactK_force`` is the opposite
of each fingertip's force on the object (Newton's third law) for the finger's tip node, and
``contactK_torque`` zero (the contact acts at the node point); the object's FMU
(:func:`block`) integrates the motion.

Pulse: ``F_pulse = A e w(tau)``, amplitude ``A`` [N] along the unit vector ``e``, with the
smooth window ``w = (tanh((tau - t_s)/t_r) - tanh((tau - t_s - T)/t_r)) / 2`` (start ``t_s``,
duration ``T``, rise time ``t_r`` [s]); its impulse is ``A T``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from .block import Block, Var
from .contact import contact_force

XYZ = ("x", "y", "z")

BODY = (
    Var("mass", "kg", "object mass (with the magnet it carries)", check="positive"),
    Var("magnet_offset_x", "m", "magnet centre relative to the object centre, x", scene=True),
    Var("magnet_offset_y", "m", "magnet centre relative to the object centre, y", scene=True),
    Var("magnet_offset_z", "m", "magnet centre relative to the object centre, z", scene=True),
    Var("gravity_x", "m/s2", "gravitational acceleration x", scene=True),
    Var("gravity_y", "m/s2", "gravitational acceleration y", scene=True),
    Var("gravity_z", "m/s2", "gravitational acceleration z", scene=True),
    Var("pulse_amplitude", "N", "force pulse amplitude A", scene=True),
    Var("pulse_direction_x", "1", "force pulse direction x", scene=True),
    Var("pulse_direction_y", "1", "force pulse direction y", scene=True),
    Var("pulse_direction_z", "1", "force pulse direction z", scene=True),
    Var("pulse_start", "s", "force pulse start t_s", scene=True),
    Var("pulse_duration", "s", "force pulse duration T", scene=True),
    Var("pulse_rise", "s", "force pulse rise time t_r", scene=True),
)
"""The parameters of the object's dynamics (its FMU)."""
CONTACT = (
    Var("radius", "m", "object radius (a sphere)", check="positive"),
    Var("tip_radius", "m", "fingertip contact radius", check="positive"),
    Var("contact_stiffness", "N/m", "fingertip contact stiffness", check="positive"),
    Var("contact_damping", "N.s/m", "fingertip contact damping", check="nonnegative"),
    Var("friction", "1", "Coulomb friction coefficient fingertip-object", check="nonnegative"),
    Var("friction_speed", "m/s", "regularisation speed v_s of the friction law", check="positive"),
)
"""The parameters of the fingertip contacts (the algebraic contact block)."""
PARAMS = BODY + CONTACT
"""The object's parameter file: both."""


def _vec(prefix: str, unit: str, text: str) -> tuple[Var, ...]:
    return tuple(Var(f"{prefix}_{c}", unit, f"{text} {c}") for c in XYZ)


def pulse_window(tau: Any, start: Any, duration: Any, rise: Any) -> Any:
    """The pulse's smooth window in [0, 1] at time ``tau`` [s] (module docstring)."""
    return 0.5 * (ca.tanh((tau - start) / rise) - ca.tanh((tau - start - duration) / rise))


def tip_force(r: Any, v: Any, tip: Any, tip_v: Any, p: dict[str, Any]) -> tuple[Any, Any]:
    """Contact force [N] of one fingertip on the object (centre ``r``, velocity ``v``) and its
    normal magnitude [N]; ``tip``, ``tip_v``: the fingertip's position [m] and velocity [m/s]."""
    d = r - tip
    rel = v - tip_v
    normal = contact_force(
        d, rel, p["radius"] + p["tip_radius"], p["contact_stiffness"], p["contact_damping"]
    )
    fn = ca.norm_2(normal)
    n = d / ca.norm_2(d)
    vt = rel - ca.dot(rel, n) * n
    friction = -p["friction"] * fn * vt / ca.sqrt(ca.dot(vt, vt) + p["friction_speed"] ** 2)
    return normal + friction, fn


def palm_force(r: Any, v: Any, point: Any, normal: Any, p: dict[str, Any]) -> tuple[Any, Any]:
    """Contact force [N] of a fixed plane (the palmar face: a point on it and its outward unit
    normal) on the object, and its normal magnitude [N]: the fingertip law with the object's
    radius alone (the plane has no radius), and the same friction."""
    gap = ca.dot(r - point, normal)
    depth = p["radius"] - gap
    fn = ca.if_else(
        depth > 0, ca.fmax(p["contact_stiffness"] * depth - p["contact_damping"] * ca.dot(v, normal), 0), 0
    )
    vt = v - ca.dot(v, normal) * normal
    friction = -p["friction"] * fn * vt / ca.sqrt(ca.dot(vt, vt) + p["friction_speed"] ** 2)
    return fn * normal + friction, fn


def contact_ports(contacts: int) -> tuple[list[tuple[str, int, str]], list[tuple[str, int, str]]]:
    """Input and output ports ``(name, size, unit)`` of :func:`contact_function`."""
    inputs = [("object_position", 3, "m"), ("object_velocity", 3, "m/s")]
    outputs = [("object_force", 3, "N")]
    for k in range(1, contacts + 1):
        inputs += [(f"contact{k}_position", 3, "m"), (f"contact{k}_velocity", 3, "m/s")]
        inputs += [(f"contact{k}_load_force", 3, "N"), (f"contact{k}_load_torque", 3, "N.m")]
        outputs += [(f"contact{k}_force", 3, "N"), (f"contact{k}_torque", 3, "N.m")]
    outputs += [(f"contact{k}_normal_force", 1, "N") for k in range(1, contacts + 1)]
    outputs += [("palm_normal_force", 1, "N")]
    return inputs, outputs


def contact_function(
    values: dict[str, float], contacts: int, palm: tuple[Any, Any] | None = None
) -> ca.Function:
    """The algebraic fingertip contacts ``y = f(u)`` (ports: :func:`contact_ports`) with the
    :data:`CONTACT` ``values`` (SI): the total contact force on the object, the force on each
    fingertip (the opposite of its contact force, plus the fingertip's other load
    ``contactK_load_force``, e.g. the magnetic force on a coil it carries: the sum a finger's one
    ``force`` input needs), its torque (``contactK_load_torque``: the contact acts at the node
    point and adds none) and the normal forces.
    ``palm``: (a point [m], the outward unit normal) of the palmar face, a fixed plane the object
    also touches (:func:`palm_force`; ``None``: no palm contact, its normal force is 0)."""
    p = {var.name: float(values[var.name]) for var in CONTACT}
    u = ca.SX.sym("u", 6 + 12 * contacts)
    r, v = u[0:3], u[3:6]
    total = ca.SX.zeros(3)
    tips, normals = [], []
    for k in range(contacts):
        base = 6 + 12 * k
        f, fn = tip_force(r, v, u[base : base + 3], u[base + 3 : base + 6], p)
        total = total + f
        tips += [u[base + 6 : base + 9] - f, u[base + 9 : base + 12]]
        normals.append(fn)
    palm_fn: Any = 0.0
    if palm is not None:
        f, palm_fn = palm_force(r, v, ca.DM(list(palm[0])), ca.DM(list(palm[1])), p)
        total = total + f
    return ca.Function(f"grasp_contact_{contacts}", [u], [ca.vertcat(total, *tips, *normals, palm_fn)])


def block(values: dict[str, float], position: tuple[float, float, float]) -> Block:
    """The object's :class:`Block` with the :data:`BODY` ``values`` (SI) and initial centre
    ``position`` [m] (at rest, clock 0).  Inputs: ``force`` (external, the magnetic force) and
    ``contact_force`` (the fingertips', from :func:`contact_function`) [N]."""
    ps = ca.SX.sym("p", len(BODY))
    p = {var.name: ps[k] for k, var in enumerate(BODY)}
    x = ca.SX.sym("x", 7)
    u = ca.SX.sym("u", 6)
    r, v, tau = x[0:3], x[3:6], x[6]
    g = ca.vertcat(p["gravity_x"], p["gravity_y"], p["gravity_z"])
    e = ca.vertcat(p["pulse_direction_x"], p["pulse_direction_y"], p["pulse_direction_z"])
    window = pulse_window(tau, p["pulse_start"], p["pulse_duration"], p["pulse_rise"])
    pulse = p["pulse_amplitude"] * window * e
    total = p["mass"] * g + pulse + u[0:3] + u[3:6]
    offset = ca.vertcat(p["magnet_offset_x"], p["magnet_offset_y"], p["magnet_offset_z"])
    y = ca.vertcat(r, v, r + offset, v, pulse, p["pulse_start"])
    xdot = ca.vertcat(v, total / p["mass"], 1.0)
    f = ca.Function("held_object", [x, u, ps], [xdot, y], ["x", "u", "p"], ["xdot", "y"])
    return Block(
        name="held_object",
        states=(
            *_vec("r", "m", "object centre (state)"),
            *_vec("v", "m/s", "object velocity (state)"),
            Var("tau", "s", "clock of the force pulse (state)"),
        ),
        inputs=(
            *_vec("force", "N", "external (magnetic) force on the object"),
            *_vec("contact_force", "N", "total fingertip contact force on the object"),
        ),
        params=BODY,
        outputs=(
            *_vec("position", "m", "object centre"),
            *_vec("velocity", "m/s", "object velocity"),
            *_vec("magnet_position", "m", "centre of the magnet the object carries"),
            *_vec("magnet_velocity", "m/s", "velocity of the magnet the object carries"),
            *_vec("pulse_force", "N", "force pulse on the object"),
            Var("held_time", "s", "start t_s of the force pulse: the held pose is the state then"),
        ),
        function=f,
        x0=(*(float(c) for c in position), 0.0, 0.0, 0.0, 0.0),
        p0=tuple(float(values[var.name]) for var in BODY),
    )
