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
from pathlib import Path
from typing import Any

from cosim_models import SCENES_DIR, STANDARD_GRAVITY

from .algorithms import ERROR_ESTIMATES
from .errors import InputError
from .master_settings import ALGORITHMS, LIMIT_POLICIES, TOLERANCE_CONTROLS
from .schema import Field, validate

F = Field

SCENE = {
    "name": F("str"),
    "description": F("str"),
    "claim": F("str", required=False, default=""),
    "stop_time": F("quantity", "s", "positive"),
    "gravity": F("vector", "m/s2", required=False, default=[0.0, 0.0, -STANDARD_GRAVITY]),
}
MASTER = {
    "algorithm": F("str", choices=ALGORITHMS, required=False, default="gauss-seidel"),
    "step": F("quantity", "s", "positive"),
    "order": F("list", required=False, default=[]),
    "rtol": F("float", check="positive", required=False, default=1e-6),
    "integrator": F("str", choices=("cvode", "radau"), required=False, default="cvode"),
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
}
COIL_DRIVES = ("voltage", "current")
DRIVER_BANDWIDTH = 6283.185307179586
"""Default closed-loop bandwidth ω_c [rad/s] of a current-driven coil (2π · 1 kHz).  Source:
estimate: a PWM current-regulating driver chopping at tens of kHz closes its current loop at
about 1 kHz, well above the paper's coil's own R/L = 500 rad/s."""
_COMMON = {"type": F("str"), "parameters": F("str"), "params": F("table", required=False, default={})}
PARTS: dict[str, dict[str, Field]] = {
    "finger": {
        **_COMMON,
        "pressure": F("quantity", "Pa", "nonnegative"),
        "base": F("vector", "m", required=False, default=[0.0, 0.0, 0.0]),
        "base_yaw": F("quantity", "rad", required=False, default=0.0),
        "axis_local": F("vector", "1", required=False, default=[0.0, 0.0, -1.0]),
        "initial": F("str", choices=("equilibrium", "straight"), required=False, default="equilibrium"),
    },
    "coil": {
        **_COMMON,
        "drive": F("str", choices=COIL_DRIVES, required=False, default="voltage"),
        "voltage": F("quantity", "V", required=False, doc='the drive voltage (drive = "voltage")'),
        "current": F(
            "quantity", "A", required=False, doc='the driver\'s current set-point (drive = "current")'
        ),
        "driver_bandwidth": F(
            "quantity", "rad/s", "positive", required=False, doc=f"default {DRIVER_BANDWIDTH:g} rad/s"
        ),
        "voltage_max": F("quantity", "V", "positive", required=False, doc="the driver's voltage ceiling"),
        "mount": F("str", required=False, default=""),
        "position": F("vector", "m", required=False),
        "axis": F("vector", "1", required=False),
        "thermal": F("any", required=False, default=True, doc='true, false or "auto"'),
        "drift_tolerance": F("float", check="positive", required=False, default=1e-3),
        "limit_policy": F("str", choices=LIMIT_POLICIES, required=False, default="flag"),
    },
    "permanent_magnet": {
        **_COMMON,
        "position": F("vector", "m", required=False),
        "mount": F("str", required=False, default=""),
        "offset_from": F("str", required=False, default=""),
        "offset": F("vector", "m", required=False),
        "axis": F("vector", "1", required=False),
    },
    "plate": {
        **_COMMON,
        "magnet": F("str", doc="the permanent_magnet part it carries"),
        "below": F("str", doc="the coil part above it"),
        "gap": F("quantity", "m", "nonnegative", doc="initial gap, coil pole face to magnet top"),
    },
    "magnetics": {
        "type": F("str"),
        "law": F("str", choices=("dipole", "ucore", "finite"), required=False, default="dipole"),
        "gap_area": F("quantity", "m2", "positive", required=False, default=1e-4),
        "min_gap": F("quantity", "m", "positive", required=False, default=5e-4),
        "elements": F("list"),
        "contact_stiffness": F("quantity", "N/m", "positive"),
        "contact_damping": F("quantity", "N.s/m", "nonnegative"),
    },
}
REPORT = {
    "contact_pair": F("list", required=False, default=[]),
    "tip": F("str", required=False, default=""),
    "force": F("str", required=False, default=""),
    "coil": F("str", required=False, default=""),
    "tips": F("list", required=False, default=[], doc="two finger parts: tip_distance"),
    "plate": F("str", required=False, default="", doc="the plate part: lift"),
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

    @property
    def name(self) -> str:
        return str(self.scene["name"])


def resolve(name_or_path: str | Path) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml":
        if not path.exists():
            raise InputError(str(path), "<file>", "scene file not found")
        return path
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
    m = re.fullmatch(r"(\[[^\]]*\]|[-+0-9.eE]+)\s*([^\s\[\]]*)", text)
    if m and m.group(1):
        try:
            value = tomllib.loads(f"v = {m.group(1)}")["v"]
        except tomllib.TOMLDecodeError:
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
    text = path.read_text()
    source = str(path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "<file>", f"invalid TOML ({exc})") from None
    if overrides:
        raw = apply_overrides(raw, overrides, source)
    return from_dict(raw, source, text)


def from_dict(raw: dict[str, Any], source: str, text: str = "") -> Scene:
    top = validate(source, "", raw, TOP)
    scene = validate(source, "scene", top["scene"], SCENE)
    if top["analysis"] is not None:
        for key in ("master", "parts", "connections", "report"):
            if top[key] is not None:
                raise InputError(source, key, "an analysis scene has no master, parts, connections or report")
        kind = top["analysis"].get("type") if isinstance(top["analysis"], dict) else None
        if kind not in ANALYSES:
            raise InputError(
                source, "analysis.type", f"unknown analysis {kind!r} (known: {', '.join(ANALYSES)})"
            )
        analysis = validate(source, "analysis", top["analysis"], ANALYSES[kind])
        return Scene(source, text, raw, scene, None, {}, [], None, analysis)
    for key in ("master", "parts", "connections"):
        if top[key] is None:
            raise InputError(
                source, key, "missing required key (a co-simulation scene needs master, parts, connections)"
            )
    master = validate(source, "master", top["master"], MASTER)
    parts_raw = top["parts"]
    if not isinstance(parts_raw, dict) or not parts_raw:
        raise InputError(source, "parts", "expected at least one [parts.NAME] table")
    parts: dict[str, dict[str, Any]] = {}
    for name, table in parts_raw.items():
        key = f"parts.{name}"
        if not isinstance(table, dict):
            raise InputError(source, key, "expected a table")
        kind = table.get("type")
        if kind not in PARTS:
            raise InputError(source, f"{key}.type", f"unknown part type {kind!r} (known: {', '.join(PARTS)})")
        parts[name] = validate(source, key, table, PARTS[kind])
        if kind == "coil":
            _coil_drive(source, key, parts[name])
    conns_raw = top["connections"]
    if not isinstance(conns_raw, list):
        raise InputError(source, "connections", "expected [[connections]] tables")
    connections = []
    for k, c in enumerate(conns_raw):
        key = f"connections[{k}]"
        c = validate(source, key, c, {"from": F("str"), "to": F("str")})
        a = _endpoint(source, f"{key}.from", c["from"], parts)
        b = _endpoint(source, f"{key}.to", c["to"], parts)
        connections.append((a[0], a[1], b[0], b[1]))
    for name, part in parts.items():
        for ref_key in ("mount", "offset_from", "magnet", "below"):
            ref = part.get(ref_key)
            if ref and ref not in parts:
                raise InputError(
                    source, f"parts.{name}.{ref_key}", f"unknown part '{ref}' (parts: {', '.join(parts)})"
                )
        if part["type"] == "magnetics":
            for e in part["elements"]:
                if e not in parts or parts[e]["type"] not in ("coil", "permanent_magnet"):
                    raise InputError(
                        source, f"parts.{name}.elements", f"'{e}' is not a coil or permanent_magnet part"
                    )
    for name in master["order"]:
        if name not in parts:
            raise InputError(source, "master.order", f"unknown part '{name}'")
    report = None
    if top["report"] is not None:
        report = validate(source, "report", top["report"], REPORT)
        for key in ("tip", "force"):
            if report[key]:
                _endpoint(source, f"report.{key}", report[key], parts)
        for key in ("coil", "plate"):
            if report[key] and report[key] not in parts:
                raise InputError(source, f"report.{key}", f"unknown part '{report[key]}'")
        for key in ("contact_pair", "tips"):
            names = report[key]
            if names and (len(names) != 2 or any(p not in parts for p in names)):
                raise InputError(source, f"report.{key}", "expected two part names")
    schedule = None
    if top["schedule"] is not None:
        schedule = _schedule(source, top["schedule"], parts, scene)
    return Scene(source, text, raw, scene, master, parts, connections, report, schedule=schedule)


def _coil_drive(source: str, key: str, part: dict[str, Any]) -> None:
    """The keys a coil's ``drive`` requires and excludes (docs/scenes.md)."""
    if part["drive"] == "voltage":
        if part["voltage"] is None:
            raise InputError(source, f"{key}.voltage", "missing required key (a quantity in [V])")
        for name in ("current", "driver_bandwidth", "voltage_max"):
            if part[name] is not None:
                raise InputError(
                    source, f"{key}.{name}", 'only for drive = "current" (this coil is voltage-driven)'
                )
        return
    if part["voltage"] is not None:
        raise InputError(
            source,
            f"{key}.voltage",
            'not with drive = "current": the driver sets the voltage (give current; '
            f"on the command line remove it with --set {key}.voltage=)",
        )
    for name, unit in (("current", "A"), ("voltage_max", "V")):
        if part[name] is None:
            raise InputError(
                source,
                f"{key}.{name}",
                f'missing required key for drive = "current" (a quantity in [{unit}])',
            )
    if part["driver_bandwidth"] is None:
        part["driver_bandwidth"] = DRIVER_BANDWIDTH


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
