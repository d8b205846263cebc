"""The ``plate`` part: a thin plate carrying a magnet on a table, below a fixed coil.

Scene table: ``magnet`` (the permanent_magnet part it carries: the plate publishes its pose),
``below`` (the fixed coil above it) and ``gap`` [m], the initial distance from the coil's pole
face to the top of the magnet.  The table height follows from the gap; the plate's FMU is
built with a neutral placement, the scene's set as FMU parameters at instantiation.

Report key ``plate = "NAME"``: ``plate_height``, ``table_force`` and ``lift`` (the plate rose
more than :data:`LIFT_HEIGHT` off the table).  The outcome (paper §III-B) gives, for each force
law, the largest gap at which the pull on the plate still exceeds its weight, found by a
bracketed root solve (Brent) on ``F(gap) - m g``, not by a sweep:

* U-core law: ``F = μ0 N² i² A_g / (4 l_g²)`` with ``l_g = gap + min_gap``, so
  the threshold is ``sqrt(μ0 N² i² A_g / (4 m g)) - min_gap`` in closed form;
* dipole law: coil and plate magnet coaxial, centre distance ``gap + d_c``.

The current is the coil's steady current at ambient temperature,
``i = V / R(T_amb)``, the most favourable case for lifting.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from cosim_models import STANDARD_GRAVITY
from cosim_models import plate as plate_model
from cosim_models.magnetics import (
    coil_moment,
    cylinder_volume,
    dipole_force,
    permanent_magnet_moment,
    ucore_force,
)
from scipy.optimize import brentq

from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts import coil as coil_part
from cosim.parts.base import COMMON, BuildContext, PartType, parameter_schema, series

F = Field

SCENE = {
    **COMMON,
    "magnet": F("str", doc="the permanent_magnet part it carries"),
    "below": F("str", doc="the coil part above it"),
    "gap": F("quantity", "m", "nonnegative", doc="initial gap, coil pole face to magnet top"),
}
PARAMETERS = parameter_schema(plate_model.PARAMS)
LIFT_HEIGHT = 1e-3
"""A plate counts as lifted when it rises this far [m] off the table."""


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The plate FMU unit resting on its table, and the pose of the magnet it carries."""
    below, magnet = part["below"], part["magnet"]
    if ctx.scene.parts[below]["type"] != "coil" or below not in ctx.fixed_pose:
        raise InputError(ctx.src, f"parts.{name}.below", "expected a coil part with a fixed position")
    if ctx.scene.parts[magnet]["type"] != "permanent_magnet":
        raise InputError(ctx.src, f"parts.{name}.magnet", "expected a permanent_magnet part")
    coil_pos, _ = ctx.pose[below]
    mv = ctx.psets[magnet].values
    pv = ctx.psets[name].values
    magnet_top = coil_pos[2] - ctx.psets[below].values["contact_radius"] - part["gap"]
    table_z = magnet_top - mv["height"] - pv["thickness"]
    values = dict(pv)
    values.update(
        magnet_height=mv["height"],
        x=float(coil_pos[0]),
        y=float(coil_pos[1]),
        table_z=table_z,
        gravity_z=float(ctx.scene.scene["gravity"][2]),
    )
    block = plate_model.block(values)
    neutral = dict(ctx.psets[name].file_values)
    neutral.update(magnet_height=mv["height"], x=0.0, y=0.0, table_z=0.0, gravity_z=-STANDARD_GRAVITY)
    ctx.fmu_unit(name, block, plate_model.block(neutral), np.asarray(block.x0))
    centre = np.array([coil_pos[0], coil_pos[1], block.x0[0] + pv["thickness"] + 0.5 * mv["height"]])
    ctx.initial[name] = {"table_z": [table_z], "magnet_position": centre.tolist()}
    ctx.pose[magnet] = (centre, np.zeros(3))


def report(
    result: Any,
    plate: str,
    spec: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """``plate = "NAME"``: its height above the table, the table force and whether it lifted."""
    out = result.outputs
    height = out[f"{plate}.height"][:, 0]
    data_vars["plate_height"] = (
        ("time",),
        height,
        {"units": "m", "long_name": "plate bottom above the table"},
    )
    data_vars["table_force"] = series(
        out[f"{plate}.table_force"], "N", "normal force of the table on the plate"
    )
    lifted = bool(np.max(height) > LIFT_HEIGHT)
    scalars["lift"] = (lifted, "1", f"the plate rose more than {LIFT_HEIGHT * 1e3:g} mm off the table")


GAP_GRID = np.geomspace(1e-4, 0.1, 120)
"""Gaps [m] at which the pull curves are tabulated (plots, notebooks)."""


def _pull_laws(assembly: Any) -> tuple[dict[str, Any], float, dict[str, float]]:
    sc = assembly.scene
    plate = sc.report["plate"] if sc.report else ""
    pp = sc.parts[plate]
    coil, magnet = pp["below"], pp["magnet"]
    mag = next(n for n, p in sc.parts.items() if p["type"] == "magnetics" and coil in p["elements"])
    cv = assembly.parameter_sets[coil].values
    mv = assembly.parameter_sets[magnet].values
    weight = assembly.parameter_sets[plate].values["mass"] * abs(float(sc.scene["gravity"][2]))
    i = abs(coil_part.steady_current(sc.parts[coil], cv))
    m_coil = coil_moment(i, cv, sc.parts[coil].get("core_law", "paper"))
    m_mag = permanent_magnet_moment(mv["remanence"], cylinder_volume(mv["diameter"], mv["height"]))
    d_c = cv["contact_radius"] + mv["contact_radius"]
    area, min_gap = sc.parts[mag]["gap_area"], sc.parts[mag]["min_gap"]

    def ucore(gap: Any) -> Any:
        return ucore_force(i, cv["turns"], area, np.asarray(gap) + min_gap)

    def dipole(gap: Any) -> Any:
        d = np.asarray(gap, dtype=float) + d_c
        z = np.zeros_like(d)
        m1 = np.stack([z, z, z + m_coil])
        m2 = np.stack([z, z, z + m_mag])
        r = np.stack([z, z, -d])  # magnet below the coil
        return dipole_force(m1, m2, r)[2]  # +z: towards the coil

    info = {"current": i, "coil_moment": m_coil, "magnet_moment": m_mag, "min_gap": min_gap, "gap_area": area}
    return {"ucore": ucore, "dipole": dipole}, weight, info


def lift_thresholds(assembly: Any) -> tuple[dict[str, float], float, dict[str, float]]:
    """Largest lifting gap [m] per law, the plate weight [N] and the inputs used."""
    laws, weight, info = _pull_laws(assembly)
    return _thresholds(laws, weight), weight, info


def _thresholds(laws: dict[str, Any], weight: float) -> dict[str, float]:
    """Per law, the largest gap [m] at which the pull exceeds ``weight`` [N] (Brent; NaN: none)."""
    out = {}
    for name, pull in laws.items():
        f = lambda g, pull=pull: float(pull(g)) - weight  # noqa: E731
        lo, hi = 1e-9, 1.0
        out[name] = brentq(f, lo, hi, xtol=1e-15, rtol=1e-14) if f(lo) > 0 > f(hi) else float("nan")
    return out


def outcome(assembly: Any, ds: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """Thresholds, pull curves and the paper-vs-simulation verdict of a run that reports a plate."""
    if not assembly.scene.report or not assembly.scene.report["plate"]:
        return ds, []
    laws, weight, info = _pull_laws(assembly)
    thresholds = _thresholds(laws, weight)
    names = list(thresholds)
    ds = ds.assign_coords(
        law=("law", np.array(names), {"long_name": "force law"}),
        gap_grid=("gap_grid", GAP_GRID, {"units": "m", "long_name": "pole face to magnet top"}),
    )
    ds["lift_threshold_gap"] = (
        ("law",),
        np.array([thresholds[n] for n in names]),
        {"units": "m", "long_name": "largest gap at which the pull exceeds the weight (root solve)"},
    )
    ds["pull_force"] = (
        ("law", "gap_grid"),
        np.array([laws[n](GAP_GRID) for n in names]),
        {"units": "N", "long_name": "magnetic pull on the plate at the steady current"},
    )
    ds["plate_weight"] = ((), weight, {"units": "N", "long_name": "plate weight m g"})
    ds["operating_current"] = (
        (),
        info["current"],
        {"units": "A", "long_name": "steady current V / R(T_amb)"},
    )
    gap0 = (
        float(assembly.scene.parts[assembly.scene.report["plate"]]["gap"]) if assembly.scene.report else 0.0
    )
    law = next(p["law"] for p in assembly.scene.parts.values() if p["type"] == "magnetics")
    lines = [
        f"initial gap {gap0 * 1e3:.1f} mm; plate weight {weight:.3f} N; steady current {info['current']:.3f} A",
        "largest lifting gap: " + ", ".join(f"{n} {thresholds[n] * 1e3:.2f} mm" for n in names),
        f"simulated with the {law} law: {'lift' if bool(ds['lift']) else 'no lift'}",
    ]
    if gap0 > max(thresholds.values()):
        lines.append(
            f"the paper's claim (lift from {gap0 * 1e2:.0f} cm) does not hold with its parameters: "
            f"the pull at {gap0 * 1e3:.0f} mm is {float(laws['ucore'](gap0)) * 1e3:.2f} mN (U-core) and "
            f"{float(laws['dipole'](gap0)) * 1e3:.2f} mN (dipole) against a weight of {weight * 1e3:.0f} mN"
        )
    return ds, lines


PART = PartType(
    name="plate",
    description="a thin plate carrying a magnet, on a table below a fixed coil (model-exchange FMU)",
    scene=SCENE,
    parameters=PARAMETERS,
    build=build,
    stage=2,
    references=("magnet", "below"),
    report_key="plate",
    report_field=F("str", required=False, default="", doc="the plate part: lift"),
    report=report,
    outcome=outcome,
)
