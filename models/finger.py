"""Lumped-parameter pneumatic soft finger (docs/physics.md, "Pneumatic finger chain"; paper §III-A).

A chain of ``n`` rigid segments of length ``l`` [m] joined by elastic joints,
in the spirit of Pozzi et al. (ICRA 2018) for the RBO Hand 2 / PneuFlex
actuator.  Joint ``j`` carries a flexion angle θ_j (rotation about the local
y axis, curling the finger towards local -z, the palmar side) and a lateral
(abduction) angle ψ_j (about the local z axis), each with stiffness and
damping.  Frames: the base sits at ``base`` [m] with yaw ``base_yaw`` [rad]
about world z; the straight finger points along the base's x axis.

Dynamics, with generalised coordinates ``q = (θ_1..θ_n, ψ_1..ψ_n)`` [rad]::

    M(q) q'' = Σ_k m_k J_kᵀ (g - J'_k q') - K (q - q_rest(p)) - D q' + J_nᵀ F + J_ωᵀ τ

* point masses ``m_k`` at nodes 1..n (segment masses, plus the mounted
  element's mass ``tip_mass`` at node n); ``M = Σ m_k J_kᵀ J_k``;
* pressure ``p`` [Pa] moves the flexion rest angles: ``θ_rest = c_p · p``
  (so the pressure torque is ``K θ_free(p)``), the lateral rest angles are 0;
* ``F`` [N] and ``τ`` [N·m] act at node n (the magnet node), ``J_n`` is the
  node's translational Jacobian and ``J_ω`` the tip frame's angular one.

The magnet axis is the tip frame's ``axis_local`` (default local -z: the pad
normal), output in world coordinates.

The block (and its FMU) computes ``q''`` by the articulated-body algorithm
(:func:`recursive_function`, O(n), one CasADi function call per segment and
pass); :func:`reference_function` forms ``M(q)`` and solves it, the former
formulation, kept to test the recursive one (docs/performance.md).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from .block import Block, Var

PARAMS = (
    Var("segment_length", "m", "length of one segment", check="positive"),
    Var("segment_mass", "kg", "mass lumped at each node", check="positive"),
    Var("tip_mass", "kg", "mass of the element mounted at the tip node", scene=True),
    Var("k_flex", "N.m/rad", "flexion stiffness per joint", check="positive"),
    Var("k_lat", "N.m/rad", "lateral stiffness per joint", check="positive"),
    Var("d_flex", "N.m.s/rad", "flexion damping per joint", check="nonnegative"),
    Var("d_lat", "N.m.s/rad", "lateral damping per joint", check="nonnegative"),
    Var("bend_per_pressure", "rad/Pa", "flexion rest angle per joint per unit pressure"),
    Var("base_x", "m", "base position x", scene=True),
    Var("base_y", "m", "base position y", scene=True),
    Var("base_z", "m", "base position z", scene=True),
    Var("base_yaw", "rad", "base rotation about world z", scene=True),
    Var("gravity_x", "m/s2", "gravitational acceleration x", scene=True),
    Var("gravity_y", "m/s2", "gravitational acceleration y", scene=True),
    Var("gravity_z", "m/s2", "gravitational acceleration z", scene=True),
    Var("axis_local_x", "1", "magnet axis in the tip frame, x", scene=True),
    Var("axis_local_y", "1", "magnet axis in the tip frame, y", scene=True),
    Var("axis_local_z", "1", "magnet axis in the tip frame, z", scene=True),
)

SEGMENTS = Var("segments", "1", "number of segments n of the chain", check="positive")
"""The chain's size: a parameter-file value that shapes the model (one FMU per segment count)."""

XYZ = ("x", "y", "z")


def _rot_y(a: Any) -> Any:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rot_z(a: Any) -> Any:
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def kinematics(q: Any, p: dict[str, Any], n: int) -> tuple[list[Any], Any, Any]:
    """Node positions [m] (n+1 3-vectors, node 0 = base), tip rotation matrix,
    and the 3 × 2n angular Jacobian of the tip frame (columns in ``q`` order)."""
    R = _rot_z(p["base_yaw"])
    pos = ca.vertcat(p["base_x"], p["base_y"], p["base_z"])
    nodes = [pos]
    ax_flex, ax_lat = [], []
    seg = ca.vertcat(p["segment_length"], 0, 0)
    for j in range(n):
        ax_lat.append(R[:, 2])
        R = R @ _rot_z(q[n + j])
        ax_flex.append(R[:, 1])
        R = R @ _rot_y(q[j])
        pos = pos + R @ seg
        nodes.append(pos)
    J_omega = ca.horzcat(*ax_flex, *ax_lat)
    return nodes, R, J_omega


def _dynamics(n: int) -> ca.Function:
    """SX function (q, qd, u, p) -> (M, b, outputs) of the chain."""
    q = ca.SX.sym("q", 2 * n)
    qd = ca.SX.sym("qd", 2 * n)
    u = ca.SX.sym("u", 7)
    ps = ca.SX.sym("p", len(PARAMS))
    p = {var.name: ps[k] for k, var in enumerate(PARAMS)}
    pressure, force, torque = u[0], u[1:4], u[4:7]
    g = ca.vertcat(p["gravity_x"], p["gravity_y"], p["gravity_z"])
    nodes, R_tip, J_omega = kinematics(q, p, n)
    M = ca.SX.zeros(2 * n, 2 * n)
    b = ca.SX.zeros(2 * n)
    potential: Any = 0
    for k in range(1, n + 1):
        mk = p["segment_mass"] + (p["tip_mass"] if k == n else 0)
        J = ca.jacobian(nodes[k], q)
        M += mk * (J.T @ J)
        b += mk * (J.T @ (g - ca.jtimes(J @ qd, q, qd)))
        potential -= mk * ca.dot(g, nodes[k])
    J_tip = ca.jacobian(nodes[n], q)
    stiff = ca.vertcat(p["k_flex"] * ca.DM.ones(n), p["k_lat"] * ca.DM.ones(n))
    damp = ca.vertcat(p["d_flex"] * ca.DM.ones(n), p["d_lat"] * ca.DM.ones(n))
    q_rest = ca.vertcat(p["bend_per_pressure"] * pressure * ca.DM.ones(n), ca.DM.zeros(n))
    b += -stiff * (q - q_rest) - damp * qd + J_tip.T @ force + J_omega.T @ torque
    potential += 0.5 * ca.sum1(stiff * (q - q_rest) ** 2)
    kinetic = 0.5 * ca.dot(qd, M @ qd)
    axis = R_tip @ ca.vertcat(p["axis_local_x"], p["axis_local_y"], p["axis_local_z"])
    y = [nodes[n], axis, J_tip @ qd]
    y += [nodes[k] for k in range(1, n)]
    y.append(kinetic + potential)
    return ca.Function("finger_dynamics", [q, qd, u, ps], [M, b, ca.vertcat(*y)])


def _skew(a: Any) -> Any:
    """The cross-product matrix of the 3-vector ``a``."""
    return ca.vertcat(ca.horzcat(0, -a[2], a[1]), ca.horzcat(a[2], 0, -a[0]), ca.horzcat(-a[1], a[0], 0))


def _crm(v: Any, m: Any) -> Any:
    """Spatial motion cross product ``v × m`` (Plücker vectors ``(ω; v_O)`` about the world origin)."""
    w, vo = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, m[:3]), ca.cross(w, m[3:]) + ca.cross(vo, m[:3]))


def _crf(v: Any, f: Any) -> Any:
    """Spatial force cross product ``v ×* f`` (forces ``(n_O; f)`` about the world origin)."""
    w, vo = v[:3], v[3:]
    return ca.vertcat(ca.cross(w, f[:3]) + ca.cross(vo, f[3:]), ca.cross(w, f[3:]))


def _point_inertia(m: Any, p: Any) -> Any:
    """Spatial inertia about the world origin of a point mass ``m`` [kg] at ``p`` [m]."""
    P = _skew(p)
    return ca.vertcat(ca.horzcat(-m * P @ P, m * P), ca.horzcat(-m * P, m * ca.SX.eye(3)))


def _segment_functions() -> tuple[ca.Function, ca.Function, ca.Function]:
    """One segment (its two revolute joints: lateral about the parent's z, flexion about the new y,
    both through the parent node; its point mass at its end node) of the three passes of the
    articulated-body algorithm, as CasADi functions the chain calls once per segment.

    ``out``: rotation, end node, spatial velocity, joint axes ``S`` and velocity products ``c``,
    the point mass's spatial inertia and bias force.  ``in``: the segment's articulated inertia
    and bias force handed to its parent, and the joint terms ``U = I^A S``, ``D = Sᵀ U``,
    ``u = τ - Sᵀ p^A`` of both joints (the body between the two joints is massless).
    ``acc``: both joint accelerations and the segment's spatial acceleration."""
    S = ca.SX.sym
    R0, o, v0 = S("R", 3, 3), S("o", 3), S("v", 6)
    psi, th, dpsi, dth, length, m = S("psi"), S("th"), S("dpsi"), S("dth"), S("l"), S("m")
    az = R0[:, 2]
    Sz = ca.vertcat(az, ca.cross(o, az))
    vm = v0 + Sz * dpsi
    cz = _crm(vm, Sz * dpsi)
    Rm = R0 @ _rot_z(psi)
    ay = Rm[:, 1]
    Sy = ca.vertcat(ay, ca.cross(o, ay))
    vj = vm + Sy * dth
    cy = _crm(vj, Sy * dth)
    Rj = Rm @ _rot_y(th)
    pj = o + Rj @ ca.vertcat(length, 0, 0)
    inertia = _point_inertia(m, pj)
    pA = _crf(vj, inertia @ vj)
    out = ca.Function(
        "finger_segment_out",
        [R0, o, v0, psi, th, dpsi, dth, length, m],
        [Rj, pj, vj, Sz, Sy, cz, cy, inertia, pA],
    )
    IA, pAj, tz, ty = S("IA", 6, 6), S("pA", 6), S("tz"), S("ty")
    Szs, Sys, czs, cys = S("Sz", 6), S("Sy", 6), S("cz", 6), S("cy", 6)
    Uy = IA @ Sys
    Dy = ca.dot(Sys, Uy)
    uy = ty - ca.dot(Sys, pAj)
    Im = IA - Uy @ Uy.T / Dy
    pm = pAj + Im @ cys + Uy * uy / Dy
    Uz = Im @ Szs
    Dz = ca.dot(Szs, Uz)
    uz = tz - ca.dot(Szs, pm)
    Ip = Im - Uz @ Uz.T / Dz
    pp = pm + Ip @ czs + Uz * uz / Dz
    inw = ca.Function(
        "finger_segment_in", [IA, pAj, Szs, Sys, czs, cys, tz, ty], [Ip, pp, Uz, Dz, uz, Uy, Dy, uy]
    )
    a0 = S("a", 6)
    Uzs, Uys, Dzs, Dys, uzs, uys = S("Uz", 6), S("Uy", 6), S("Dz"), S("Dy"), S("uz"), S("uy")
    a1 = a0 + czs
    ddpsi = (uzs - ca.dot(Uzs, a1)) / Dzs
    a2 = a1 + Szs * ddpsi + cys
    ddth = (uys - ca.dot(Uys, a2)) / Dys
    aj = a2 + Sys * ddth
    acc = ca.Function(
        "finger_segment_acc", [a0, Szs, Sys, czs, cys, Uzs, Uys, Dzs, Dys, uzs, uys], [ddpsi, ddth, aj]
    )
    return out, inw, acc


def recursive_function(n: int) -> ca.Function:
    """(x, u, p) -> (xdot, y) of the chain by the articulated-body algorithm (Featherstone 2008,
    ch. 7) in world coordinates: O(n) operations, the segment functions called n times each (the
    generated C code holds each once).  Gravity enters as the base's spatial acceleration
    ``(0; -g)``; the tip force ``F`` and torque ``τ`` act on the last segment as ``(p_n × F + τ; F)``.
    The same equations as :func:`reference_function`, which forms ``M(q)`` and solves it."""
    out_f, in_f, acc_f = _segment_functions()
    X = ca.MX.sym("x", 4 * n)
    U = ca.MX.sym("u", 7)
    P = ca.MX.sym("p", len(PARAMS))
    p = {var.name: P[k] for k, var in enumerate(PARAMS)}
    th, psi = X[:n], X[n : 2 * n]
    dth, dpsi = X[2 * n : 3 * n], X[3 * n :]
    pressure, force, torque = U[0], U[1:4], U[4:7]
    g = ca.vertcat(p["gravity_x"], p["gravity_y"], p["gravity_z"])
    R = _rot_z(p["base_yaw"])
    o = ca.vertcat(p["base_x"], p["base_y"], p["base_z"])
    v = ca.MX.zeros(6)
    seg: list[dict[str, Any]] = []
    for j in range(n):
        m = p["segment_mass"] + (p["tip_mass"] if j == n - 1 else 0)
        R, pj, v, Sz, Sy, cz, cy, inertia, pA = out_f(
            R, o, v, psi[j], th[j], dpsi[j], dth[j], p["segment_length"], m
        )
        seg.append(dict(R=R, p=pj, v=v, Sz=Sz, Sy=Sy, cz=cz, cy=cy, I=inertia, pA=pA, m=m))
        o = pj
    tip = seg[-1]
    seg[-1]["pA"] = tip["pA"] - ca.vertcat(ca.cross(tip["p"], force) + torque, force)
    tz = -p["k_lat"] * psi - p["d_lat"] * dpsi
    ty = -p["k_flex"] * (th - p["bend_per_pressure"] * pressure) - p["d_flex"] * dth
    IA, pA = seg[-1]["I"], seg[-1]["pA"]
    inv: list[Any] = [None] * n
    for j in range(n - 1, -1, -1):
        s = seg[j]
        Ip, pp, Uz, Dz, uz, Uy, Dy, uy = in_f(IA, pA, s["Sz"], s["Sy"], s["cz"], s["cy"], tz[j], ty[j])
        inv[j] = (Uz, Dz, uz, Uy, Dy, uy)
        if j > 0:
            IA, pA = seg[j - 1]["I"] + Ip, seg[j - 1]["pA"] + pp
    a = ca.vertcat(0, 0, 0, -g)
    ddth, ddpsi = [], []
    for j in range(n):
        s = seg[j]
        Uz, Dz, uz, Uy, Dy, uy = inv[j]
        dp_, dt_, a = acc_f(a, s["Sz"], s["Sy"], s["cz"], s["cy"], Uz, Uy, Dz, Dy, uz, uy)
        ddpsi.append(dp_)
        ddth.append(dt_)
    xdot = ca.vertcat(dth, dpsi, *ddth, *ddpsi)

    def vel(s: dict[str, Any]) -> Any:  # the velocity of the segment's end node [m/s]
        return s["v"][3:] + ca.cross(s["v"][:3], s["p"])

    kinetic = sum(0.5 * s["m"] * ca.sumsqr(vel(s)) for s in seg)
    potential = -sum(s["m"] * ca.dot(g, s["p"]) for s in seg)
    stiff_e = 0.5 * (
        p["k_flex"] * ca.sumsqr(th - p["bend_per_pressure"] * pressure) + p["k_lat"] * ca.sumsqr(psi)
    )
    axis = tip["R"] @ ca.vertcat(p["axis_local_x"], p["axis_local_y"], p["axis_local_z"])
    y = [tip["p"], axis, vel(tip)] + [seg[k]["p"] for k in range(n - 1)] + [kinetic + potential + stiff_e]
    return ca.Function(f"finger{n}", [X, U, P], [xdot, ca.vertcat(*y)], ["x", "u", "p"], ["xdot", "y"])


def outputs(n: int) -> tuple[Var, ...]:
    out = [Var(f"tip_position_{c}", "m", f"magnet node position {c}") for c in XYZ]
    out += [Var(f"tip_axis_{c}", "1", f"magnet axis (unit vector) {c}") for c in XYZ]
    out += [Var(f"tip_velocity_{c}", "m/s", f"magnet node velocity {c}") for c in XYZ]
    for k in range(1, n):
        out += [Var(f"node{k}_position_{c}", "m", f"node {k} position {c}") for c in XYZ]
    out.append(Var("mechanical_energy", "J", "kinetic + elastic + gravitational energy"))
    return tuple(out)


def states(n: int) -> tuple[Var, ...]:
    s = [Var(f"flex_{j + 1}", "rad", f"flexion angle of joint {j + 1}") for j in range(n)]
    s += [Var(f"lat_{j + 1}", "rad", f"lateral angle of joint {j + 1}") for j in range(n)]
    s += [Var(f"flex_rate_{j + 1}", "rad/s", f"flexion rate of joint {j + 1}") for j in range(n)]
    s += [Var(f"lat_rate_{j + 1}", "rad/s", f"lateral rate of joint {j + 1}") for j in range(n)]
    return tuple(s)


INPUTS = (
    Var("pressure", "Pa", "actuation pressure"),
    Var("force_x", "N", "external force at the magnet node x"),
    Var("force_y", "N", "external force at the magnet node y"),
    Var("force_z", "N", "external force at the magnet node z"),
    Var("torque_x", "N.m", "external torque on the tip frame x"),
    Var("torque_y", "N.m", "external torque on the tip frame y"),
    Var("torque_z", "N.m", "external torque on the tip frame z"),
)


def block(values: dict[str, float], segments: int) -> Block:
    """The finger :class:`Block` with ``segments`` joints and parameter ``values`` (SI)."""
    n = int(segments)
    f = recursive_function(n)
    return Block(
        name=f"finger{n}",
        states=states(n),
        inputs=INPUTS,
        params=PARAMS,
        outputs=outputs(n),
        function=f,
        x0=tuple([0.0] * (4 * n)),
        p0=tuple(float(values[var.name]) for var in PARAMS),
        options={"segments": n},
    )


def reference_function(n: int) -> ca.Function:
    """(x, u, p) -> (xdot, y) by the former formulation: ``M(q)`` and ``b(q, q')`` as one expanded
    expression, ``q'' = M⁻¹ b`` by an LDL factorisation (O(n³); kept to test the recursive one)."""
    dyn = _dynamics(n)
    x = ca.MX.sym("x", 4 * n)
    u = ca.MX.sym("u", 7)
    ps = ca.MX.sym("p", len(PARAMS))
    q, qd = x[: 2 * n], x[2 * n :]
    M, b, y = dyn(q, qd, u, ps)
    qdd = ca.solve(M, b, "ldl")
    return ca.Function(f"finger{n}", [x, u, ps], [ca.vertcat(qd, qdd), y], ["x", "u", "p"], ["xdot", "y"])


def static_function(n: int) -> ca.Function:
    """(q, u, p) -> generalised static residual b(q, q'=0) [N·m] of the chain."""
    dyn = _dynamics(n)
    q = ca.SX.sym("q", 2 * n)
    u = ca.SX.sym("u", 7)
    ps = ca.SX.sym("p", len(PARAMS))
    _, b, _ = dyn(q, ca.SX.zeros(2 * n), u, ps)
    return ca.Function("finger_static", [q, u, ps], [b])
