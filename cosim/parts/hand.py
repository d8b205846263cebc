"""The ``hand`` part: a palm and its fingers from one parameter set, on shared pressure lines.

Scene table: ``parameters`` (a hand parameter set, e.g. ``rbo_hand``), ``lines`` (the pressure
of each pressure line, ``{ flexion = { value = 10, unit = "kPa" } }``), ``fingers`` (the fingers
the scene needs, default every finger of the set), ``position`` [m] and ``yaw`` [rad] (the palm
frame in the world), ``tip_axis`` (the fingertip element's axis in the tip frame for every
finger; default each finger's ``axis_local`` of the set), ``initial`` and ``finger_params``
(overrides of every finger's parameter set).

The hand is expanded by the scene loader (:data:`cosim.parts.base.Expand`): each chosen finger
becomes a ``finger`` part named ``HAND_FINGER`` (``hand_index`` for the finger ``index`` of the
part ``hand``), with its own finger parameter set, its base and yaw placed by the palm frame
and the pressure of its line.  The scene's coils mount on those names and its connections name
their ports (``hand_index.tip_position``).  The hand part itself builds no unit: it publishes
the palm's pose (centre of its palmar face [m], outward normal) for parts placed relative to
it (``offset_from = "hand"``).

Hand parameter file (kind ``hand``, read here: it has tables, not only ``[values]``)::

    description = "..."
    [palm]                      # every value with unit and source
    centre = { value = [..], unit = "mm", source = "..." }   # palmar face centre, palm frame
    width = ...; length = ...; thickness = ...
    [fingers.index]
    parameters = "pneuflex"     # the finger parameter set
    line = "flexion"            # its pressure line
    source = "..."              # where the finger's set and line come from
    base = { value = [..], unit = "mm", source = "..." }      # palm frame
    yaw = { value = 0, unit = "deg", source = "..." }
    axis_local = { value = [0, 0, -1], unit = "1", source = "..." }
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cosim.core import limits
from cosim.core.schema import Field, quantity, validate
from cosim.errors import InputError
from cosim.parts.base import BuildContext, Expansion, PartType, resolve_parameters

F = Field

SCENE = {
    "type": F("str"),
    "parameters": F("str", doc="the hand parameter set (a bundled name or a path to a .toml file)"),
    "lines": F("table", doc="pressure of each pressure line: { NAME = { value, unit } } in [Pa]"),
    "fingers": F("list", required=False, default=[], doc="the fingers the scene needs (default: all)"),
    "position": F("vector", "m", required=False, default=[0.0, 0.0, 0.0], doc="palm frame origin"),
    "yaw": F("quantity", "rad", required=False, default=0.0, doc="palm frame rotation about world z"),
    "tip_axis": F("vector", "1", required=False, doc="fingertip element axis in the tip frame (all fingers)"),
    "initial": F("str", choices=("equilibrium", "straight"), required=False, default="equilibrium"),
    "finger_params": F("table", required=False, default={}, doc="overrides of every finger's parameter set"),
}
PALM = {
    "centre": F("vector", "m", doc="centre of the palmar face in the palm frame"),
    "width": F("quantity", "m", "positive", doc="palm width (across the fingers)"),
    "length": F("quantity", "m", "positive", doc="palm length (along the fingers)"),
    "thickness": F("quantity", "m", "positive"),
}
FINGER = {
    "parameters": F("str", doc="the finger parameter set"),
    "line": F("str", doc="the pressure line that inflates it"),
    "source": F("str", doc="where the finger's set and line come from"),
    "base": F("vector", "m", doc="finger base in the palm frame"),
    "yaw": F("quantity", "rad", doc="finger direction about the palm's z axis"),
    "axis_local": F("vector", "1", doc="fingertip element axis in the tip frame"),
}
PRESSURE = F("quantity", "Pa", "nonnegative")
PALM_NORMAL = np.array([0.0, 0.0, -1.0])
"""The palmar face's outward normal in the palm frame: the fingers curl towards palm -z."""


def _sourced(where: str, key: str, table: dict[str, Any], schema: dict[str, Field]) -> None:
    """Every quantity of ``table`` carries a non-empty ``source``."""
    for name, fld in schema.items():
        raw = table.get(name)
        if fld.kind in ("quantity", "vector") and isinstance(raw, dict):
            if not isinstance(raw.get("source"), str) or not raw["source"].strip():
                raise InputError(where, f"{key}.{name}", "every value needs a source")


def load(name_or_path: str, source: str = "<scene>", key: str = "parameters") -> dict[str, Any]:
    """The validated hand set: ``{"description", "palm", "fingers": {name: table}}`` (SI)."""
    path = resolve_parameters(name_or_path, source, key)
    where = str(path)
    data = limits.parse_toml(limits.read_text(path, "parameter file"), where)
    top = validate(where, "", data, {"description": F("str"), "palm": F("table"), "fingers": F("table")})
    _sourced(where, "palm", top["palm"], PALM)
    palm = validate(where, "palm", top["palm"], PALM)
    if not top["fingers"]:
        raise InputError(where, "fingers", "expected at least one [fingers.NAME] table")
    fingers = {}
    for name, table in top["fingers"].items():
        _sourced(where, f"fingers.{name}", table if isinstance(table, dict) else {}, FINGER)
        fingers[name] = validate(where, f"fingers.{name}", table, FINGER)
    return {"description": top["description"], "palm": palm, "fingers": fingers, "path": where}


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _chosen(source: str, name: str, part: dict[str, Any], fingers: dict[str, Any]) -> list[str]:
    chosen = list(part["fingers"]) or list(fingers)
    for f in chosen:
        if f not in fingers:
            raise InputError(
                source, f"parts.{name}.fingers", f"unknown finger '{f}' (the set has: {', '.join(fingers)})"
            )
    if len(set(chosen)) != len(chosen):
        raise InputError(source, f"parts.{name}.fingers", "each finger once")
    return chosen


def _line_pressures(source: str, name: str, part: dict[str, Any], used: set[str]) -> dict[str, float]:
    """The pressure [Pa] of each line the chosen fingers use; a line they do not use is an error."""
    lines = part["lines"]
    out = {}
    for line in sorted(used):
        if line not in lines:
            raise InputError(source, f"parts.{name}.lines.{line}", "missing pressure of this line [Pa]")
        out[line] = quantity(source, f"parts.{name}.lines.{line}", PRESSURE, lines[line])
    extra = sorted(set(lines) - used)
    if extra:
        raise InputError(
            source,
            f"parts.{name}.lines.{extra[0]}",
            f"no chosen finger is on this line (lines: {', '.join(sorted(used))})",
        )
    return out


def expand(source: str, name: str, part: dict[str, Any]) -> Expansion:
    """The hand's fingers as ``finger`` parts ``NAME_FINGER`` (module docstring); no connections."""
    hand = load(part["parameters"], source, f"parts.{name}.parameters")
    fingers = hand["fingers"]
    chosen = _chosen(source, name, part, fingers)
    pressures = _line_pressures(source, name, part, {fingers[f]["line"] for f in chosen})
    rot, origin = _rot_z(part["yaw"]), np.asarray(part["position"], dtype=float)
    parts = {}
    for f in chosen:
        spec = fingers[f]
        axis = part["tip_axis"] if part["tip_axis"] is not None else spec["axis_local"]
        parts[f"{name}_{f}"] = {
            "type": "finger",
            "parameters": spec["parameters"],
            "params": dict(part["finger_params"]),
            "pressure": {"value": pressures[spec["line"]], "unit": "Pa"},
            "base": {"value": (origin + rot @ np.asarray(spec["base"])).tolist(), "unit": "m"},
            "base_yaw": {"value": float(part["yaw"] + spec["yaw"]), "unit": "rad"},
            "axis_local": {"value": [float(c) for c in axis], "unit": "1"},
            "initial": part["initial"],
        }
    return parts, []


def palm_pose(part: dict[str, Any], hand: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """World position [m] of the palmar face's centre and its outward normal."""
    rot = _rot_z(part["yaw"])
    centre = np.asarray(part["position"], dtype=float) + rot @ np.asarray(hand["palm"]["centre"])
    return centre, rot @ PALM_NORMAL


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """No unit (the fingers are parts of their own): the palm's pose for parts placed on it."""
    hand = load(part["parameters"], ctx.src, f"parts.{name}.parameters")
    centre, normal = palm_pose(part, hand)
    ctx.pose[name] = (centre, normal)
    ctx.initial[name] = {"palm_centre": centre.tolist(), "palm_normal": normal.tolist()}


PART = PartType(
    name="hand",
    description="a palm and its fingers from one parameter set, on shared pressure lines (expands to fingers)",
    scene=SCENE,
    build=build,
    stage=0,
    expand=expand,
)
