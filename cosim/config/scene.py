"""Scenes: TOML data files validated against a declared schema on load.

A scene names the parts it needs (``[parts.NAME]`` with a ``type``), the
connections between their ports (``[[connections]]``), the master settings
and what to report.  Quantities are ``{ value = ..., unit = "..." }`` tables
converted to SI on load; unknown keys, wrong types, unit mismatches, missing
parts and non-physical values are one-line :class:`~cosim.errors.InputError` s.
See ``docs/scenes.md`` for the full schema.
"""

from __future__ import annotations

import copy
import re
import tomllib
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

from cosim_models import SCENES_DIR, STANDARD_GRAVITY

from cosim.config import params
from cosim.core import limits
from cosim.core.algorithms import ERROR_ESTIMATES
from cosim.core.schema import Field, validate
from cosim.errors import InputError
from cosim.master.settings import ALGORITHMS, TOLERANCE_CONTROLS
from cosim.parts import GENERIC_REPORT, REGISTRY, report_schema
from cosim.parts.base import check_reference
from cosim.units import DEFAULT_RTOL, INTEGRATORS

F = Field

SCENE = {
    "name": F("str"),
    "description": F("str"),
    "claim": F("str", required=False, default=""),
    "stop_time": F("quantity", "s", "positive"),
    "gravity": F("vector", "m/s2", required=False, default=[0.0, 0.0, -STANDARD_GRAVITY]),
}
MASTER = {
    "algorithm": F("str", choices=ALGORITHMS, required=False, default="auto"),
    "step": F("quantity", "s", "positive"),
    "order": F("list", required=False, default=[]),
    "rtol": F("float", check="positive", required=False, default=DEFAULT_RTOL),
    "integrator": F("str", choices=INTEGRATORS, required=False, default=INTEGRATORS[0]),
    # co-simulation numerics (docs/numerics.md); absent keys keep the master's defaults
    "extrapolation": F("int", check="nonnegative", required=False),
    "coupling_tolerance": F("float", check="positive", required=False),
    "max_iterations": F("int", check="positive", required=False),
    "adaptive": F("bool", required=False),
    "tolerance": F("float", check="positive", required=False),
    "step_min": F("quantity", "s", "positive", required=False),
    "step_max": F("quantity", "s", "positive", required=False),
    "error_estimate": F("str", choices=ERROR_ESTIMATES, required=False),
    "tolerance_control": F("str", choices=TOLERANCE_CONTROLS, required=False),
    "max_passes": F("int", check="positive", required=False),
    "cvode_history": F("bool", required=False),  # CVODE continues across macro steps (docs/performance.md)
    # the coupling error estimate of fixed-step runs (docs/reliability.md)
    "accuracy": F("float", check="positive", required=False),
    "error_samples": F("int", check="nonnegative", required=False, maximum=10_000),
}
ANALYSES: dict[str, dict[str, Field]] = {
    # paper eq. 1, Fig. 1: sequential funnels of a free dipole near a fixed one
    "funnel": {
        "type": F("str"),
        "fixed": F("str", doc="parameter set of the fixed permanent magnet"),
        "free": F("str", doc="parameter set of the free permanent magnet"),
        "fixed_axis": F("vector", "1", required=False, default=[0.0, 0.0, 1.0]),
        "free_orientation": F("str", choices=("aligned", "fixed"), required=False, default="aligned"),
        "free_axis": F("vector", "1", required=False, default=[0.0, 0.0, 1.0]),
        "start": F("vector", "m", doc="initial offset of the free dipole from the fixed one"),
        "radius": F("quantity", "m", "positive", doc="neighbourhood radius"),
        "rings": F("int", check="positive", required=False, default=8),
        "directions": F("int", check="positive", required=False, default=36),
        "plane": F("str", choices=("xy", "xz", "yz"), required=False, default="xz"),
        "max_steps": F("int", check="positive", required=False, default=200),
    },
    # paper Fig. 6: two fingertip coils holding a thin object of relative permeability 1
    "thin_object": {
        "type": F("str"),
        "coil": F("str", doc="parameter set of both fingertip coils"),
        "voltage": F("quantity", "V"),
        "thickness": F("vector", "m", size=2, doc="[min, max] thickness range"),
        "points": F("int", check="positive", required=False, default=101),
        "object_mass": F("quantity", "kg", "positive"),
        "friction": F("float", check="positive", doc="friction coefficient fingertip-object"),
    },
}
TOP = {
    "scene": F("table"),
    "master": F("table", required=False, default=None),
    "parts": F("table", required=False, default=None),
    "connections": F("table", required=False, default=None),
    "report": F("table", required=False, default=None),
    "analysis": F("table", required=False, default=None),
    "schedule": F("table", required=False, default=None),
}
SCHEDULE = {
    "problem": F("str", choices=("soft_landing", "long_hold")),
    "coil": F("str", doc="the coil part whose voltage is scheduled"),
    "target": F("str", doc="the element the coil lands on and holds"),
    "intervals": F("int", check="positive"),
    "horizon": F("quantity", "s", "positive", doc="arrival time (soft_landing) or hold time (long_hold)"),
    "ramp": F("quantity", "s", "nonnegative", required=False, default=0.0),
    "voltage_max": F("quantity", "V", "positive"),
    "current_max": F("quantity", "A", "positive"),
    "temperature_max": F("quantity", "K", "positive"),
    "temperature_margin": F("quantity", "K", "nonnegative", required=False, default=0.0),
    "approach_speed_max": F("quantity", "m/s", "positive", required=False, default=None),
    "holding_force": F("quantity", "N", "nonnegative", required=False, default=0.0),
    "baseline_current": F("quantity", "A", "positive"),
    "gap_tolerance": F("quantity", "m", "positive", required=False, default=1e-4),
    "temperature_tolerance": F("quantity", "K", "positive", required=False, default=0.05),
    "time_tolerance": F("quantity", "s", "nonnegative", required=False, default=0.0),
    "collocation_degree": F("int", check="positive", required=False, default=3),
    "max_iterations": F("int", check="positive", required=False, default=300),
}
"""The optional ``[schedule]`` table: an optimal current schedule (docs/scheduling.md)."""


@dataclass
class Scene:
    """A validated scene: SI values, the source text and where it came from."""

    source: str
    text: str
    raw: dict[str, Any]
    scene: dict[str, Any]
    master: dict[str, Any] | None
    parts: dict[str, dict[str, Any]]
    connections: list[tuple[str, str, str, str]]
    report: dict[str, Any] | None
    analysis: dict[str, Any] | None = None
    """For analysis scenes (funnel, thin_object): no parts, no master."""
    schedule: dict[str, Any] | None = None
    """The validated ``[schedule]`` table (SI values), if the scene has one."""
    expanded: dict[str, list[str]] = dataclass_field(default_factory=dict)
    """Parts whose type expands them (``hand``) -> the names of the parts they added."""

    @property
    def name(self) -> str:
        return str(self.scene["name"])


def resolve(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not (path.exists() or path.is_symlink()):
            raise InputError(str(path), "<file>", "scene file not found")
        return path
    if len(str(name_or_path)) > 255 or not re.fullmatch(r"[\w.-]+", str(name_or_path)):
        raise InputError(str(name_or_path)[:80], "<scene>", "expected a bundled scene name or a .toml path")
    bundled = SCENES_DIR / f"{name_or_path}.toml"
    if bundled.exists():
        return bundled
    known = ", ".join(sorted(p.stem for p in SCENES_DIR.glob("*.toml")))
    raise InputError(
        str(name_or_path), "<scene>", f"unknown scene (bundled: {known}, or a path to a .toml file)"
    )


def _endpoint(source: str, key: str, text: Any, parts: dict[str, Any]) -> tuple[str, str]:
    if not isinstance(text, str) or not re.fullmatch(r"[A-Za-z_]\w*\.\w+", text):
        raise InputError(source, key, f"expected 'part.port', got {text!r}")
    part, port = text.split(".", 1)
    if part not in parts:
        raise InputError(source, key, f"unknown part '{part}' (parts: {', '.join(parts)})")
    return part, port


def parse_value(text: str) -> Any:
    """A ``--set`` value: ``12``, ``12 V``, ``[25, 10, 4] mm``, ``true``, ``dipole``."""
    text = text.strip()
    m = re.fullmatch(r"(\[[^\]]*\]|[-+]?(?:nan|inf)(?=\s|$)|[-+0-9.eE_]+)\s*([^\s\[\]]*)", text)
    if m and m.group(1):
        try:
            value = tomllib.loads(f"v = {m.group(1)}")["v"]
        except (tomllib.TOMLDecodeError, ValueError):
            return text
        return (value, m.group(2) or None)
    if text in ("true", "false"):
        return text == "true"
    return text


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any], source: str) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides; a quantity keeps its unit if none is given.

    An empty value (``--set parts.coil.voltage=``) removes the key (its default applies).
    """
    data = copy.deepcopy(data)
    for key, value in overrides.items():
        path = key.split(".")
        node: Any = data
        for part in path[:-1]:
            if not isinstance(node, dict):
                raise InputError(source, key, "not a table along this path")
            node = node.setdefault(part, {})
        leaf = path[-1]
        if not isinstance(node, dict):
            raise InputError(source, key, "not a table along this path")
        if isinstance(value, str) and not value.strip():
            node.pop(leaf, None)
            continue
        if isinstance(value, str):
            value = parse_value(value)
        if isinstance(value, tuple):
            number, unit = value
            old = node.get(leaf)
            if unit is None:
                if isinstance(old, dict) and "unit" in old:
                    unit = old["unit"]
                else:
                    node[leaf] = number
                    continue
            node[leaf] = {"value": number, "unit": unit}
        else:
            node[leaf] = value
    return data


def load(name_or_path: str | Path, overrides: dict[str, Any] | None = None) -> Scene:
    """Load, override and validate a scene (bundled name or path)."""
    path = resolve(name_or_path)
    text = limits.read_text(path, "scene file")
    source = str(path)
    raw = limits.parse_toml(text, source)
    if overrides:
        raw = apply_overrides(raw, overrides, source)
        limits.check_tree(raw, source)
    return from_dict(raw, source, text)


def from_dict(raw: dict[str, Any], source: str, text: str = "") -> Scene:
    """Validate a scene's raw TOML data (``source`` names the file in errors)."""
    top = validate(source, "", raw, TOP)
    scene = validate(source, "scene", top["scene"], SCENE)
    if not re.fullmatch(r"[A-Za-z0-9_][\w.-]{0,99}", scene["name"]):
        raise InputError(
            source,
            "scene.name",
            f"expected a name of letters, digits, '_', '-' and '.' (no path), got {scene['name'][:40]!r}",
        )
    if top["analysis"] is not None:
        return _analysis_scene(source, text, raw, top, scene)
    for key in ("master", "parts", "connections"):
        if top[key] is None:
            raise InputError(
                source, key, "missing required key (a co-simulation scene needs master, parts, connections)"
            )
    master = validate(source, "master", top["master"], MASTER)
    parts = _parts(source, top["parts"])
    expanded, generated = _expand(source, parts)
    _check_parts(source, parts)
    connections = _connections(source, top["connections"], parts, generated)
    for name in master["order"]:
        if name not in parts:
            raise InputError(source, "master.order", f"unknown part '{name}'")
    report = _report(source, top["report"], parts) if top["report"] is not None else None
    schedule = None
    if top["schedule"] is not None:
        schedule = _schedule(source, top["schedule"], parts, scene)
    return Scene(
        source, text, raw, scene, master, parts, connections, report, schedule=schedule, expanded=expanded
    )


def _analysis_scene(
    source: str, text: str, raw: dict[str, Any], top: dict[str, Any], scene: dict[str, Any]
) -> Scene:
    """An analysis scene (``[analysis]``): no master, parts, connections or report."""
    for key in ("master", "parts", "connections", "report"):
        if top[key] is not None:
            raise InputError(source, key, "an analysis scene has no master, parts, connections or report")
    kind = top["analysis"].get("type") if isinstance(top["analysis"], dict) else None
    if kind not in ANALYSES:
        raise InputError(source, "analysis.type", f"unknown analysis {kind!r} (known: {', '.join(ANALYSES)})")
    analysis = validate(source, "analysis", top["analysis"], ANALYSES[kind])
    return Scene(source, text, raw, scene, None, {}, [], None, analysis)


def _parts(source: str, parts_raw: Any) -> dict[str, dict[str, Any]]:
    """Every ``[parts.NAME]`` table against its part type's schema, then the part types' checks."""
    if not isinstance(parts_raw, dict) or not parts_raw:
        raise InputError(source, "parts", "expected at least one [parts.NAME] table")
    parts: dict[str, dict[str, Any]] = {}
    for name, table in parts_raw.items():
        key = f"parts.{name}"
        if not isinstance(table, dict):
            raise InputError(source, key, "expected a table")
        kind = table.get("type")
        if kind not in REGISTRY:
            raise InputError(
                source, f"{key}.type", f"unknown part type {kind!r} (known: {', '.join(REGISTRY)})"
            )
        parts[name] = validate(source, key, table, REGISTRY[kind].scene)
    return parts


def _expand(
    source: str, parts: dict[str, dict[str, Any]]
) -> tuple[dict[str, list[str]], list[tuple[str, str, str]]]:
    """Run the ``expand`` hooks (:data:`cosim.parts.base.Expand`): each adds its parts to
    ``parts`` (validated against their types' schemas) and returns its connections as
    ``(key, from, to)``.  Returns ``part -> added names`` and the connections."""
    expanded: dict[str, list[str]] = {}
    generated: list[tuple[str, str, str]] = []
    for name in list(parts):
        hook = REGISTRY[parts[name]["type"]].expand
        if hook is None:
            continue
        new_parts, new_connections = hook(source, name, parts[name])
        for sub, table in new_parts.items():
            if sub in parts:
                raise InputError(source, f"parts.{sub}", f"also a part of '{name}' (rename one of them)")
            kind = table.get("type")
            if kind not in REGISTRY or REGISTRY[kind].expand is not None:
                raise InputError(
                    source, f"parts.{name}", f"expands to '{sub}' of a type that cannot be added"
                )
            parts[sub] = validate(source, f"parts.{name} ({sub})", table, REGISTRY[kind].scene)
        expanded[name] = list(new_parts)
        generated += [(f"parts.{name} (connection {k})", a, b) for k, (a, b) in enumerate(new_connections)]
    return expanded, generated


def _check_parts(source: str, parts: dict[str, dict[str, Any]]) -> None:
    """The references and ``check`` hooks of every part (the expanded parts included)."""
    for name, part in parts.items():
        part_type = REGISTRY[part["type"]]
        for ref_key in part_type.references:
            if part[ref_key]:
                check_reference(source, f"parts.{name}.{ref_key}", part[ref_key], parts)
        if part_type.check is not None:
            part_type.check(source, name, part, parts, params.load)


def _connections(
    source: str, conns_raw: Any, parts: dict[str, Any], generated: list[tuple[str, str, str]] | None = None
) -> list[tuple[str, str, str, str]]:
    """``[[connections]]`` (then the expanded parts' ``generated`` ones, ``(key, from, to)``) as
    ``(from part, port, to part, port)``; both parts must exist."""
    if not isinstance(conns_raw, list):
        raise InputError(source, "connections", "expected [[connections]] tables")
    connections = []
    fed: dict[tuple[str, str], tuple[str, str]] = {}  # input port -> (connection, its source)
    tables = [(f"connections[{k}]", c) for k, c in enumerate(conns_raw)]
    tables += [(key, {"from": a, "to": b}) for key, a, b in generated or []]
    for key, c in tables:
        c = validate(source, key, c, {"from": F("str"), "to": F("str")})
        a = _endpoint(source, f"{key}.from", c["from"], parts)
        b = _endpoint(source, f"{key}.to", c["to"], parts)
        if b in fed:
            j, first = fed[b]
            raise InputError(
                source,
                f"{key}.to",
                f"input '{c['to']}' is already fed by {j} from '{first}'; "
                f"a second source '{c['from']}' would silently win (one source per input)",
            )
        fed[b] = (key, c["from"])
        connections.append((a[0], a[1], b[0], b[1]))
    return connections


def _report(source: str, table: Any, parts: dict[str, Any]) -> dict[str, Any]:
    """The ``[report]`` table: endpoints are ``part.port``, part keys name parts of the scene."""
    schema = report_schema()
    report = validate(source, "report", table, schema)
    for key in GENERIC_REPORT:
        if report[key]:
            _endpoint(source, f"report.{key}", report[key], parts)
    for key, field in schema.items():
        value = report[key]
        if key in GENERIC_REPORT or not value:  # the part types' keys name parts
            continue
        if field.kind == "list" and (len(value) != 2 or any(p not in parts for p in value)):
            raise InputError(source, f"report.{key}", "expected two part names")
        if field.kind == "str" and value not in parts:
            raise InputError(source, f"report.{key}", f"unknown part '{value}'")
    return report


def _schedule(
    source: str, table: Any, parts: dict[str, dict[str, Any]], scene: dict[str, Any]
) -> dict[str, Any]:
    """The optional ``[schedule]`` table (optimal current schedule, docs/scheduling.md)."""
    s = validate(source, "schedule", table, SCHEDULE)
    if s["coil"] not in parts or parts[s["coil"]]["type"] != "coil":
        raise InputError(source, "schedule.coil", f"expected the name of a coil part, got '{s['coil']}'")
    if s["target"] not in parts or parts[s["target"]]["type"] not in ("coil", "permanent_magnet"):
        raise InputError(
            source, "schedule.target", f"expected a coil or permanent_magnet part, got '{s['target']}'"
        )
    if s["horizon"] > scene["stop_time"]:
        raise InputError(source, "schedule.horizon", "expected at most the scene's stop_time")
    if s["ramp"] >= s["horizon"]:
        raise InputError(source, "schedule.ramp", "expected less than schedule.horizon")
    if s["problem"] == "soft_landing" and s["approach_speed_max"] is None:
        raise InputError(
            source, "schedule.approach_speed_max", "missing required key for problem soft_landing"
        )
    return s
