"""The ``permanent_magnet`` part: a cylindrical magnet as a constant unit (it does not move).

Scene table: where it is, one of ``position`` [m], ``mount`` (the plate that carries it: the
plate part publishes its pose) or ``offset_from`` another element's initial position plus
``offset`` [m] (taking that element's axis unless ``axis`` is given).  Its outputs are the
magnetic block's element inputs: ``position``, ``axis``, ``velocity`` (zero) and ``moment``
``m = (B_r / μ0) V`` (docs/physics.md, "Point dipoles").
"""

from __future__ import annotations

from typing import Any

import numpy as np
from cosim_models.magnetics import PERMANENT_MAGNET, cylinder_volume, permanent_magnet_moment

from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts.base import COMMON, BuildContext, PartType, parameter_schema, unit_vector
from cosim.units.native import ConstantUnit
from cosim.units.protocol import ports_from

F = Field

SCENE = {
    **COMMON,
    "position": F("vector", "m", required=False),
    "mount": F("str", required=False, default=""),
    "offset_from": F("str", required=False, default=""),
    "offset": F("vector", "m", required=False),
    "axis": F("vector", "1", required=False),
}
PARAMETERS = parameter_schema(PERMANENT_MAGNET)
PORTS = (("position", 3, "m"), ("axis", 3, "1"), ("velocity", 3, "m/s"), ("moment", 1, "A.m2"))
"""The constant unit's outputs: an element of the magnetic block."""


def _position(ctx: BuildContext, name: str, part: dict[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """Initial position [m] and, when it follows from the placement, the axis."""
    key = f"parts.{name}"
    if part["mount"]:
        if name not in ctx.pose:
            raise InputError(ctx.src, f"{key}.mount", "expected a plate part that carries this magnet")
        return ctx.pose[name][0], None
    if part["position"] is not None:
        return np.asarray(part["position"], dtype=float), None
    if part["offset_from"] and part["offset"] is not None:
        ref = part["offset_from"]
        if ref not in ctx.pose:
            raise InputError(
                ctx.src,
                f"{key}.offset_from",
                f"'{ref}' has no initial pose (a coil on a finger, or a placed element)",
            )
        return ctx.pose[ref][0] + np.asarray(part["offset"], dtype=float), ctx.pose[ref][1]
    raise InputError(ctx.src, key, "expected 'position', 'mount', or 'offset_from' with 'offset'")


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """A constant unit with the magnet's pose and moment."""
    pv = ctx.psets[name].values
    pos, axis = _position(ctx, name, part)
    if part["axis"] is not None:
        axis = np.asarray(part["axis"], dtype=float)
    axis = unit_vector(ctx.src, f"parts.{name}.axis", axis if axis is not None else [0, 0, 0])
    moment = permanent_magnet_moment(pv["remanence"], cylinder_volume(pv["diameter"], pv["height"]))
    ctx.pose[name] = (pos, axis)
    ctx.initial[name] = {"position": pos.tolist(), "axis": axis.tolist(), "moment": [moment]}
    ctx.units.append(
        ConstantUnit(name, ports_from(list(PORTS)), np.concatenate([pos, axis, np.zeros(3), [moment]]))
    )


PART = PartType(
    name="permanent_magnet",
    description="a fixed cylindrical permanent magnet (constant unit)",
    scene=SCENE,
    parameters=PARAMETERS,
    build=build,
    stage=3,
    references=("mount", "offset_from"),
)
