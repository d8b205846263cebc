"""The ``magnetics`` part: the magnetic interaction of a scene's coils and magnets (native unit).

Scene table: ``elements`` (the coil and permanent_magnet parts that interact), ``law``
(``"dipole"``: point dipoles; ``"ucore"``: the paper's U-core magnetic-circuit law, with
``gap_area`` [m²] and residual air gap ``min_gap`` [m]; ``"finite"``: exact finite-size magnets
with magpylib) and the contact law between the elements (``contact_stiffness`` [N/m],
``contact_damping`` [N·s/m]; ``contact``: ``"sphere"``, centre distance and contact radii, or
``"shape"``, the elements' real cylinders, docs/physics.md, "Objects, table and contact").  Fixed coils give their pose to the block directly.

Report key ``contact_pair = [A, B]``: ``gap`` (centre distance minus contact distance),
``contact_time`` and ``final_gap``; the outcome states the contact time.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from cosim_models.shapes import Cylinder

from cosim.core.events import contact_time
from cosim.core.schema import Field
from cosim.errors import CosimError, InputError
from cosim.parts.base import BuildContext, PartType, series
from cosim.units import magnetics as magnetic_block
from cosim.units.protocol import Unit

F = Field

LAWS = ("dipole", "ucore", "finite")
CONTACTS = magnetic_block.CONTACTS
ELEMENT_TYPES = ("coil", "permanent_magnet")
SCENE = {
    "type": F("str"),
    "law": F("str", choices=LAWS, required=False, default="dipole"),
    "gap_area": F("quantity", "m2", "positive", required=False, default=1e-4),
    "min_gap": F("quantity", "m", "positive", required=False, default=5e-4),
    "elements": F("list"),
    "contact_stiffness": F("quantity", "N/m", "positive"),
    "contact_damping": F("quantity", "N.s/m", "nonnegative"),
    "contact": F(
        "str",
        choices=CONTACTS,
        required=False,
        default="sphere",
        doc='"sphere": centre distance and contact radii; "shape": the real cylinders (signed distance, torque)',
    ),
}


def check(source: str, name: str, part: dict[str, Any], parts: dict[str, dict[str, Any]], load: Any) -> None:
    """Every element is a coil or permanent_magnet part of the scene, each listed once."""
    twice = sorted({e for e in part["elements"] if part["elements"].count(e) > 1})
    if twice:
        raise InputError(
            source, f"parts.{name}.elements", f"'{twice[0]}' is listed twice (each element once)"
        )
    for e in part["elements"]:
        if e not in parts or parts[e]["type"] not in ELEMENT_TYPES:
            raise InputError(
                source, f"parts.{name}.elements", f"'{e}' is not a coil or permanent_magnet part"
            )


def cylinder(values: dict[str, float], kind: str) -> Cylinder:
    """The solid cylinder of an element for the shape contact: a coil's ``diameter`` × ``length``
    (winding and core), a magnet's ``diameter`` × ``height``."""
    length = values["length"] if kind == "coil" else values["height"]
    return Cylinder(0.5 * values["diameter"], 0.5 * length)


def _unit(ctx: BuildContext, name: str, part: dict[str, Any]) -> Unit:
    shape = part["contact"] == "shape"
    elements = [
        magnetic_block.Element(
            e,
            ctx.psets[e].values["contact_radius"],
            ctx.psets[e].values["turns"] if ctx.scene.parts[e]["type"] == "coil" else 0.0,
            cylinder(ctx.psets[e].values, ctx.scene.parts[e]["type"]) if shape else None,
        )
        for e in part["elements"]
    ]
    if part["law"] == "finite":  # exact finite-size magnets (magpylib), evaluated at macro steps
        from cosim.units import finite

        laws = {e: ctx.scene.parts[e].get("core_law", "paper") for e in part["elements"]}
        try:
            geometry = finite.geometry_from_parameter_sets(ctx.psets, part["elements"], core_laws=laws)
        except ValueError as exc:
            raise CosimError(str(exc)) from None
        return finite.finite_unit(
            name,
            elements,
            part["contact_stiffness"],
            part["contact_damping"],
            geometry,
            contact=part["contact"],
        )
    law = magnetic_block.Law(part["law"], part["gap_area"], part["min_gap"])
    return magnetic_block.magnetics_unit(
        name, elements, part["contact_stiffness"], part["contact_damping"], law, part["contact"]
    )


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The magnetic unit; a fixed coil's pose becomes a fixed input of it."""
    try:
        ctx.units.append(_unit(ctx, name, part))
    except CosimError as exc:
        raise InputError(ctx.src, f"parts.{name}.law", str(exc)) from None
    for e in part["elements"]:
        if e in ctx.fixed_pose:  # a fixed coil gives its pose to the block directly
            pos, axis = ctx.pose[e]
            ctx.fixed[(name, f"{e}_position")] = pos
            ctx.fixed[(name, f"{e}_axis")] = axis
            ctx.fixed[(name, f"{e}_velocity")] = np.zeros(3)


def report(
    result: Any,
    pair: list[str],
    spec: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """``contact_pair = [A, B]``: the pair's gap, first contact and final gap."""
    out, units = result.outputs, result.units
    a, b = pair
    key = next(k for k in out if k.endswith(f".gap_{a}_{b}") or k.endswith(f".gap_{b}_{a}"))
    gap = out[key][:, 0]
    data_vars["gap"] = series(
        out[key], units[key], "centre distance minus contact distance of the contact pair"
    )
    ct = contact_time(result.time, gap)
    scalars["contact_time"] = (ct, "s", "first time the gap reaches zero (NaN: no contact)")
    scalars["final_gap"] = (float(gap[-1]), "m", "gap at the end of the run")


def outcome(assembly: Any, ds: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """The contact time of the reported pair."""
    if "contact_time" not in ds:
        return ds, []
    ct = float(ds["contact_time"])
    return ds, [f"contact at {ct * 1e3:.1f} ms" if np.isfinite(ct) else "no contact"]


PART = PartType(
    name="magnetics",
    description="the magnetic interaction (forces, torques, contact) of coils and magnets (native unit)",
    scene=SCENE,
    build=build,
    stage=4,
    check=check,
    report_key="contact_pair",
    report_field=F("list", required=False, default=[]),
    report=report,
    outcome=outcome,
)
