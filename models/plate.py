"""A thin plate carrying a magnet, resting on a table (docs/physics.md, "Objects, table and contact"; paper §III-B).

A rigid body guided along the gap normal (world z): one translational degree
of freedom, height ``z`` [m] of the plate's bottom face and its rate ``vz``
[m/s].  Gravity acts on the plate's mass; the table is a unilateral
spring-damper contact at ``z = table_z`` (:func:`cosim_models.contact`'s law,
along one axis); the external force ``force`` [N] (its z component) is the
magnetic pull.  The magnet sits on top of the plate at half its length, its
centre ``thickness + magnet_height/2`` above the plate's bottom face.

The plate is guided (no tilt, no lateral motion): the paper's question is
only whether the pull exceeds the weight, and at which gap.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from .block import Block, Var

PARAMS = (
    Var("mass", "kg", "plate mass including its magnet", check="positive"),
    Var("thickness", "m", "plate thickness", check="positive"),
    Var("magnet_height", "m", "height of the magnet on the plate", scene=True),
    Var("x", "m", "plate position x (fixed)", scene=True),
    Var("y", "m", "plate position y (fixed)", scene=True),
    Var("table_z", "m", "table surface height", scene=True),
    Var("table_stiffness", "N/m", "table contact stiffness", check="positive"),
    Var("table_damping", "N.s/m", "table contact damping", check="nonnegative"),
    Var("gravity_z", "m/s2", "gravitational acceleration z", scene=True),
)

OUTPUTS = (
    Var("magnet_position_x", "m", "magnet centre x"),
    Var("magnet_position_y", "m", "magnet centre y"),
    Var("magnet_position_z", "m", "magnet centre z"),
    Var("magnet_velocity_x", "m/s", "magnet velocity x"),
    Var("magnet_velocity_y", "m/s", "magnet velocity y"),
    Var("magnet_velocity_z", "m/s", "magnet velocity z"),
    Var("height", "m", "plate bottom face above the table"),
    Var("table_force", "N", "normal force of the table on the plate"),
)


def table_force(z: Any, vz: Any, p: dict[str, Any]) -> Any:
    """Unilateral table force [N] (upwards) on the plate bottom at height ``z``."""
    depth = p["table_z"] - z
    push = ca.fmax(p["table_stiffness"] * depth - p["table_damping"] * vz, 0.0)
    return ca.if_else(depth > 0, push, 0.0)


def block(values: dict[str, float]) -> Block:
    """The plate :class:`Block` with parameter ``values`` (SI)."""
    ps = ca.SX.sym("p", len(PARAMS))
    p = {var.name: ps[k] for k, var in enumerate(PARAMS)}
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u", 3)
    z, vz = x[0], x[1]
    fn = table_force(z, vz, p)
    az = (u[2] + fn) / p["mass"] + p["gravity_z"]
    zc = z + p["thickness"] + 0.5 * p["magnet_height"]
    y = ca.vertcat(p["x"], p["y"], zc, 0, 0, vz, z - p["table_z"], fn)
    f = ca.Function("plate", [x, u, ps], [ca.vertcat(vz, az), y], ["x", "u", "p"], ["xdot", "y"])
    rest = float(values["table_z"]) + float(values["mass"]) * float(values["gravity_z"]) / float(
        values["table_stiffness"]
    )
    return Block(
        name="plate",
        states=(
            Var("z", "m", "plate bottom height (state)"),
            Var("vz", "m/s", "plate vertical velocity (state)"),
        ),
        inputs=(
            Var("force_x", "N", "external force x (unused: the plate is guided)"),
            Var("force_y", "N", "external force y (unused: the plate is guided)"),
            Var("force_z", "N", "external force z"),
        ),
        params=PARAMS,
        outputs=OUTPUTS,
        function=f,
        x0=(rest, 0.0),
        p0=tuple(float(values[var.name]) for var in PARAMS),
    )
