"""Study files: TOML data validated against a declared schema, expanded into cases.

A study names a base scene, the parameters to vary (any scene key, as a grid,
an explicit case list or a Latin hypercube), the metrics to keep, optional
decimated time series and the master settings.  Unknown keys, parameters that
are not keys of the base scene, empty ranges, unit mismatches and the like are
one-line :class:`~cosim.errors.InputError` s naming the study file and the key.
Parameter keys are checked by applying them to the base scene and validating
it (:func:`cosim.scene.load`) and the parameter sets of its parts; a
*non-physical value* is not a study error: that case is run and recorded as
``failed`` with the scene's message.  See ``docs/studies.md``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import params, quantities
from . import scene as scene_mod
from .errors import InputError
from .master import ALGORITHMS
from .schema import Field, validate

F = Field
DESIGNS = ("grid", "cases", "latin_hypercube")
DERIVATIONS = ("current_at_R20",)
RESERVED = {"case", "time", "xyz", "status", "message", "wall_time", "session", "success", "case_index"}

TOP = {
    "study": F("table"),
    "parameters": F("table"),
    "results": F("table"),
    "master": F("table", required=False, default={}),
    "overrides": F("table", required=False, default={}),
    "success": F("table", required=False, default={}),
}
STUDY = {
    "name": F("str"),
    "description": F("str", required=False, default=""),
    "scene": F("str", doc="a bundled scene name or a scene .toml path (relative to the study file)"),
    "design": F("str", choices=DESIGNS),
    "samples": F("int", check="positive", required=False, doc="number of Latin hypercube samples"),
    "seed": F("int", check="nonnegative", required=False, doc="seed of the Latin hypercube"),
}
MASTER = {
    "algorithm": F("str", choices=ALGORITHMS, required=False),
    "step": F("quantity", "s", "positive", required=False),
    "stop_time": F("quantity", "s", "positive", required=False),
    "rtol": F("float", check="positive", required=False),
    "integrator": F("str", choices=("cvode", "radau"), required=False),
}
PARAMETER = {
    "key": F("str", doc="the scene key to set, e.g. parts.coil.voltage"),
    "values": F("any", required=False),
    "start": F("float", required=False),
    "stop": F("float", required=False),
    "num": F("int", check="nonnegative", required=False),
    "step": F("float", required=False),
    "low": F("float", required=False),
    "high": F("float", required=False),
    "unit": F("str", required=False),
    "spacing": F("str", choices=("linear", "log"), required=False, default="linear"),
    "direction": F("any", required=False),
    "derive": F("str", choices=DERIVATIONS, required=False),
    "long_name": F("str", required=False, default=""),
}
RESULTS = {
    "metrics": F("list", doc="names of scalar variables of the scene's dataset"),
    "timeseries": F("list", required=False, default=[]),
    "interval": F("quantity", "s", "positive", required=False),
}
CRITERION = {"min": F("float", required=False), "max": F("float", required=False), "unit": F("str")}


@dataclass
class Parameter:
    """One swept parameter: the overrides it produces and its coordinate values (SI)."""

    name: str
    key: str
    kind: str  # number | vector | str | bool
    overrides: list[Any]  # the values given to the scene, one per level (grid) or case
    coord: list[Any]  # coordinate values: SI numbers, SI vectors, strings or 0/1
    unit: str  # SI unit of the coordinate ("1" for strings and bools)
    long_name: str
    aux: dict[str, Any] = field(default_factory=dict)  # derived coordinate: key, values, unit, long_name


@dataclass
class Study:
    """A validated study and its cases (each case: the overrides of the base scene)."""

    source: str
    text: str
    name: str
    description: str
    design: str
    scene_path: Path
    scene_text: str
    parameters: list[Parameter]
    cases: list[dict[str, Any]]
    levels: list[tuple[int, ...]]  # per case: the index of each parameter's level (grid) or (case,)
    metrics: list[str]
    timeseries: list[str]
    interval: float | None
    master: dict[str, Any]
    fixed: dict[str, Any]
    success: dict[str, dict[str, Any]]
    seed: int | None

    @property
    def shape(self) -> tuple[int, ...]:
        if self.design == "grid":
            return tuple(len(p.coord) for p in self.parameters)
        return (len(self.cases),)

    @property
    def fingerprint(self) -> str:
        """Hash of everything that determines the results (not comments or layout of the file)."""
        spec = {
            "scene_text": self.scene_text,
            "cases": self.cases,
            "master": self.master,
            "metrics": self.metrics,
            "timeseries": self.timeseries,
            "interval": self.interval,
            "design": self.design,
            "parameters": [(p.name, p.key) for p in self.parameters],
        }
        return hashlib.sha256(json.dumps(spec, sort_keys=True, default=list).encode()).hexdigest()

    def case_label(self, index: int) -> str:
        """``name=value unit, ...`` of a case, for summaries."""
        out = []
        for p, lvl in zip(self.parameters, self._levels_of(index), strict=True):
            value = p.coord[lvl]
            if p.kind in ("number", "vector"):
                text = (
                    f"[{', '.join(f'{v:.4g}' for v in value)}]"
                    if p.kind == "vector"
                    else f"{float(value):.4g}"
                )
                out.append(f"{p.name}={text} {p.unit}")
            else:
                out.append(f"{p.name}={value}")
        return ", ".join(out)

    def _levels_of(self, index: int) -> tuple[int, ...]:
        if self.design == "grid":
            return self.levels[index]
        return tuple(index for _ in self.parameters)


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _field(raw_scene: dict[str, Any], key: str) -> Field | None:
    """The schema field of a scene key (None if the key has no declared field)."""
    path = key.split(".")
    if len(path) == 2 and path[0] == "scene":
        return scene_mod.SCENE.get(path[1])
    if len(path) == 2 and path[0] == "master":
        return scene_mod.MASTER.get(path[1])
    if len(path) >= 3 and path[0] == "parts":
        part = raw_scene.get("parts", {}).get(path[1], {})
        kind = part.get("type") if isinstance(part, dict) else None
        if len(path) == 3:
            return scene_mod.PARTS.get(str(kind), {}).get(path[2])
        if len(path) == 4 and path[2] == "params":
            return params.SCHEMAS.get(str(kind), {}).get(path[3])
    return None


def _file_unit(raw_scene: dict[str, Any], key: str) -> str | None:
    node: Any = raw_scene
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node.get("unit") if isinstance(node, dict) else None


def check_overrides(scene_path: Path, overrides: dict[str, Any]) -> scene_mod.Scene:
    """Load the scene with ``overrides`` and validate the parameter sets of its parts."""
    sc = scene_mod.load(scene_path, overrides)
    for name, part in sc.parts.items():
        if part["type"] in params.SCHEMAS:
            params.load(
                part["parameters"],
                part["type"],
                sc.source,
                f"parts.{name}.parameters",
                overrides=part["params"],
            )
    return sc


def _value_error(exc: InputError) -> bool:
    """A non-physical or non-finite value: the case runs and fails, the study file is fine."""
    return "(non-physical)" in exc.expected or "expected a finite number" in exc.expected


def _levels(source: str, name: str, t: dict[str, Any], design: str) -> list[Any]:
    """The raw values of a parameter table: ``values``, a range or (LHS) ``low``/``high``."""
    forms = [
        f
        for f, ks in (("values", ("values",)), ("range", ("start", "stop")), ("lhs", ("low", "high")))
        if any(t.get(k) is not None for k in ks)
    ]
    where = f"parameters.{name}"
    expect = {
        "grid": "values or start/stop with num or step",
        "cases": "values (one per case)",
        "latin_hypercube": "low and high",
    }[design]
    if len(forms) != 1:
        raise InputError(source, where, f"expected exactly one of: {expect}")
    form = forms[0]
    allowed = {"grid": ("values", "range"), "cases": ("values",), "latin_hypercube": ("lhs",)}[design]
    if form not in allowed:
        raise InputError(source, where, f"a {design} design takes {expect}")
    if form == "values":
        values = t["values"]
        if not isinstance(values, list):
            raise InputError(source, f"{where}.values", "expected a list of values")
        if not values:
            raise InputError(source, f"{where}.values", "empty list of values")
        return values
    if form == "lhs":
        low, high = t.get("low"), t.get("high")
        if low is None or high is None:
            raise InputError(source, where, "expected both low and high")
        if not high > low:
            raise InputError(
                source, f"{where}.high", f"expected high > low, got low = {low:g}, high = {high:g}"
            )
        if t["spacing"] == "log" and not low > 0:
            raise InputError(source, f"{where}.low", "log spacing needs low > 0")
        return [float(low), float(high)]
    start, stop, num, step = t.get("start"), t.get("stop"), t.get("num"), t.get("step")
    if start is None or stop is None or (num is None) == (step is None):
        raise InputError(source, where, "a range needs start, stop and exactly one of num or step")
    if num is not None:
        if num == 0:
            raise InputError(source, f"{where}.num", "empty range (num = 0)")
        if t["spacing"] == "log":
            if not (start > 0 and stop > 0):
                raise InputError(source, where, "log spacing needs start > 0 and stop > 0")
            return [float(v) for v in np.geomspace(start, stop, num)]
        return [float(v) for v in np.linspace(start, stop, num)]
    if t["spacing"] == "log":
        raise InputError(source, f"{where}.spacing", "log spacing takes num, not step")
    if not step:
        raise InputError(source, f"{where}.step", "expected a non-zero step")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count < 1:
        raise InputError(source, where, f"empty range (start = {start:g}, stop = {stop:g}, step = {step:g})")
    return [float(start + k * step) for k in range(count)]


def _kind(source: str, where: str, values: list[Any]) -> str:
    if all(_is_number(v) for v in values):
        return "number"
    if all(isinstance(v, list) and v and all(_is_number(c) for c in v) for v in values):
        if len({len(v) for v in values}) != 1:
            raise InputError(source, where, "expected vectors of equal length")
        return "vector"
    if all(isinstance(v, str) for v in values):
        return "str"
    if all(isinstance(v, bool) for v in values):
        return "bool"
    raise InputError(
        source, where, "expected values of one kind: numbers, lists of numbers, strings or booleans"
    )


def _parameter(
    source: str,
    name: str,
    t: dict[str, Any],
    raw: list[Any],
    checks: list[Any],
    scene_path: Path,
    raw_scene: dict[str, Any],
    fixed: dict[str, Any],
) -> Parameter:
    """A parameter from its validated table ``t`` and its raw levels ``raw`` (in the table's unit).

    ``checks``: the raw values applied to the base scene to check the key.
    """
    where = f"parameters.{name}"
    key = t["key"]
    kind = _kind(source, f"{where}.values", raw)
    unit = t["unit"]
    if unit is not None:
        if kind not in ("number", "vector"):
            raise InputError(source, f"{where}.unit", f"a unit needs numeric values, got {kind} values")
        try:
            quantities.parse(unit)
        except quantities.UnitError as exc:
            raise InputError(source, f"{where}.unit", str(exc)) from None
    if key in fixed:
        raise InputError(source, f"{where}.key", f"'{key}' is also set in [overrides]")
    path = key.split(".")
    scene_parts = raw_scene.get("parts", {})
    if path[0] == "parts" and len(path) > 2 and path[1] not in scene_parts:
        raise InputError(
            source,
            f"{where}.key",
            f"'{key}': no part '{path[1]}' in the scene (parts: {', '.join(scene_parts)})",
        )
    fld = _field(raw_scene, key)
    if fld is None:  # not a declared key: the check below reports it; no conversion meanwhile
        si_unit = unit or _file_unit(raw_scene, key) or "1"
    else:
        si_unit = fld.unit if fld.kind in ("quantity", "vector", "float", "int") else "1"
    direction = t["direction"]
    unit_dir: list[float] = []
    if direction is not None:
        if kind != "number" or not isinstance(direction, list) or not all(_is_number(c) for c in direction):
            raise InputError(source, f"{where}.direction", "expected a list of numbers, with numeric values")
        norm = math.sqrt(sum(float(c) ** 2 for c in direction))
        if norm == 0:
            raise InputError(source, f"{where}.direction", "expected a non-zero vector")
        unit_dir = [float(c) / norm for c in direction]

    def to_si(v: float) -> float:
        u = unit or _file_unit(raw_scene, key) or si_unit
        try:
            return quantities.to_si(float(v), u, si_unit)
        except quantities.UnitError as exc:
            raise InputError(source, f"{where}.unit", f"{key}: unit mismatch: {exc}") from None

    long_name = t["long_name"]
    aux: dict[str, Any] = {}
    r20 = 0.0
    if t["derive"] == "current_at_R20":
        m = re.fullmatch(r"parts\.(\w+)\.voltage", key)
        part = raw_scene.get("parts", {}).get(m.group(1), {}) if m else {}
        if not m or not isinstance(part, dict) or part.get("type") != "coil":
            raise InputError(
                source, f"{where}.derive", "current_at_R20 needs key = 'parts.COIL.voltage' of a coil part"
            )
        if kind != "number":
            raise InputError(source, f"{where}.derive", "current_at_R20 needs numeric values (currents)")
        coil = check_overrides(scene_path, fixed).parts[m.group(1)]
        r20 = params.load(
            coil["parameters"], "coil", source, f"parts.{m.group(1)}.parameters", overrides=coil["params"]
        ).values["R20"]
        try:
            quantities.to_si(1.0, unit or "A", "A")
        except quantities.UnitError as exc:
            raise InputError(source, f"{where}.unit", f"expected a current: {exc}") from None
        si_unit = "A"
        long_name = long_name or (
            f"nominal coil current ({key} = current x R20, R20 = {r20:g} Ohm: the steady current at 20 degC)"
        )

    def convert(values: list[Any]) -> tuple[list[Any], list[Any], list[Any]]:
        """-> (scene overrides, coordinate values, derived coordinate values)."""
        if t["derive"] == "current_at_R20":
            amps = [quantities.to_si(float(v), unit or "A", "A") for v in values]
            volts = [a * r20 for a in amps]
            return [(v, "V") for v in volts], amps, volts
        if direction is not None:
            lengths = [to_si(v) for v in values]
            return (
                [([float(v) * c for c in unit_dir], unit) for v in values],
                lengths,
                [[x * c for c in unit_dir] for x in lengths],
            )
        if kind == "number":
            return [(v, unit) for v in values], [to_si(v) for v in values], []
        if kind == "vector":
            return (
                [([float(c) for c in v], unit) for v in values],
                [[to_si(c) for c in v] for v in values],
                [],
            )
        return list(values), ([int(v) for v in values] if kind == "bool" else list(values)), []

    overrides, coord, derived = convert(raw)
    if t["derive"] == "current_at_R20":
        aux = {"key": key, "values": derived, "unit": "V", "long_name": f"scene key {key} (= {name} x R20)"}
    elif direction is not None:
        aux = {"key": key, "values": derived, "unit": si_unit, "long_name": f"scene key {key}"}
        long_name = long_name or f"length of {key} along [{', '.join(f'{c:g}' for c in direction)}]"
    long_name = long_name or f"scene key {key}"
    # the key must be a key of the base scene: apply each distinct value and validate
    seen: set[str] = set()
    scene_name = raw_scene.get("scene", {}).get("name", str(scene_path))
    for value in convert(checks)[0]:
        tag = json.dumps(value, default=list)
        if tag in seen:
            continue
        seen.add(tag)
        try:
            check_overrides(scene_path, {**fixed, key: value})
        except InputError as exc:
            if _value_error(exc):
                continue
            raise InputError(
                source,
                f"{where}.key",
                f"'{key}' does not fit scene '{scene_name}' ({exc.key}: {exc.expected})",
            ) from None
    return Parameter(name, key, kind, overrides, coord, si_unit if kind != "str" else "1", long_name, aux)


def _spread(t: dict[str, Any], low: float, high: float, u: np.ndarray) -> list[float]:
    if t["spacing"] == "log":
        return [float(v) for v in np.exp(np.log(low) + u * (np.log(high) - np.log(low)))]
    return [float(v) for v in low + u * (high - low)]


def _latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1): one point in each of n equal strata per dimension."""
    rng = np.random.default_rng(seed)
    u = np.empty((n, d))
    for j in range(d):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return u


def load(path: str | Path) -> Study:
    """Load and validate a study file; expand it into cases."""
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise InputError(source, "<file>", "study file not found")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "<file>", f"invalid TOML ({exc})") from None
    top = validate(source, "", data, TOP)
    st = validate(source, "study", top["study"], STUDY)
    scene_ref = st["scene"]
    candidate = Path(scene_ref)
    if candidate.suffix == ".toml" and not candidate.is_absolute():
        candidate = path.parent / candidate
    try:
        scene_path = scene_mod.resolve(candidate if candidate.suffix == ".toml" else scene_ref)
    except InputError as exc:
        raise InputError(source, "study.scene", f"{exc.expected} ({exc.source})") from None
    scene_text = scene_path.read_text()
    try:
        raw_scene = tomllib.loads(scene_text)
        check_overrides(scene_path, {})
    except (tomllib.TOMLDecodeError, InputError) as exc:
        raise InputError(source, "study.scene", f"the base scene is not valid: {exc}") from None

    master = validate(source, "master", top["master"], MASTER)
    master = {k: v for k, v in master.items() if v is not None}
    fixed: dict[str, Any] = {}
    if not isinstance(top["overrides"], dict):
        raise InputError(source, "overrides", "expected a table of scene key = value")
    for key, value in top["overrides"].items():
        fixed[key] = value
    for name in ("rtol", "integrator"):
        if name in master:
            fixed[f"master.{name}"] = master.pop(name)
    try:
        check_overrides(scene_path, fixed)
    except InputError as exc:
        bad = next((k for k in fixed if exc.key.startswith(k) or k.startswith(exc.key)), exc.key)
        raise InputError(source, f'overrides."{bad}"', f"{exc.key}: {exc.expected}") from None

    design = st["design"]
    if design == "latin_hypercube":
        for k in ("samples", "seed"):
            if st[k] is None:
                raise InputError(source, f"study.{k}", f"a latin_hypercube design needs '{k}'")
    else:
        for k in ("samples", "seed"):
            if st[k] is not None:
                raise InputError(source, f"study.{k}", f"'{k}' is only for a latin_hypercube design")
    ptable = top["parameters"]
    if not isinstance(ptable, dict) or not ptable:
        raise InputError(source, "parameters", "expected at least one [parameters.NAME] table")
    tables: dict[str, dict[str, Any]] = {}
    raws: dict[str, list[Any]] = {}
    for n, t in ptable.items():
        where = f"parameters.{n}"
        if not re.fullmatch(r"[A-Za-z_]\w*", n) or n in RESERVED:
            raise InputError(
                source, where, f"expected an identifier as name, not one of {', '.join(sorted(RESERVED))}"
            )
        tables[n] = validate(source, where, t, PARAMETER)
        raws[n] = _levels(source, n, tables[n], design)
    if design == "latin_hypercube":
        u = _latin_hypercube(int(st["samples"]), len(tables), int(st["seed"]))
        plist = []
        for j, (n, t) in enumerate(tables.items()):
            bounds = raws[n]
            sampled = _spread(t, bounds[0], bounds[1], u[:, j])
            plist.append(_parameter(source, n, t, sampled, bounds, scene_path, raw_scene, fixed))
    else:
        plist = [
            _parameter(source, n, t, raws[n], raws[n], scene_path, raw_scene, fixed)
            for n, t in tables.items()
        ]
    keys = [p.key for p in plist]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup:
        raise InputError(source, "parameters", f"scene key '{dup}' is swept twice")
    swept = set(keys)
    for p in plist:
        m = re.fullmatch(r"parts\.(\w+)\.voltage", p.key)
        if (
            p.aux
            and m
            and (f"parts.{m.group(1)}.params.R20" in swept or f"parts.{m.group(1)}.parameters" in swept)
        ):
            raise InputError(
                source, f"parameters.{p.name}.derive", "current_at_R20 cannot be used while R20 is swept"
            )
    for name, skey in (
        ("step", "master.step"),
        ("algorithm", "master.algorithm"),
        ("stop_time", "scene.stop_time"),
    ):
        if name in master and skey in swept:
            raise InputError(source, f"master.{name}", f"'{skey}' is also swept as a parameter")

    levels: list[tuple[int, ...]]
    if design == "grid":
        levels = list(itertools.product(*(range(len(p.overrides)) for p in plist)))
    elif design == "cases":
        lengths = {p.name: len(p.overrides) for p in plist}
        if len(set(lengths.values())) != 1:
            raise InputError(
                source,
                "parameters",
                f"a cases design needs one value per case for each parameter, got {lengths}",
            )
        levels = [tuple(k for _ in plist) for k in range(len(plist[0].overrides))]
    else:
        levels = [tuple(k for _ in plist) for k in range(int(st["samples"]))]
    cases = [{p.key: p.overrides[lvl] for p, lvl in zip(plist, lv, strict=True)} | fixed for lv in levels]

    res = validate(source, "results", top["results"], RESULTS)
    metrics = res["metrics"]
    if not metrics:
        raise InputError(source, "results.metrics", "expected at least one metric name")
    series = list(res["timeseries"])
    interval = res["interval"]
    if series and interval is None:
        raise InputError(
            source, "results.interval", "missing required key (the sampling interval of the time series)"
        )
    if interval is not None and not series:
        raise InputError(source, "results.interval", "an interval needs results.timeseries")
    success: dict[str, dict[str, Any]] = {}
    if not isinstance(top["success"], dict):
        raise InputError(source, "success", "expected a table of metric = { min, max, unit }")
    for metric, crit in top["success"].items():
        c = validate(source, f"success.{metric}", crit, CRITERION)
        if metric not in metrics:
            raise InputError(
                source, f"success.{metric}", f"not a kept metric (metrics: {', '.join(metrics)})"
            )
        if c["min"] is None and c["max"] is None:
            raise InputError(source, f"success.{metric}", "expected min, max or both")
        success[metric] = c
    return Study(
        source,
        text,
        st["name"],
        st["description"],
        design,
        scene_path,
        scene_text,
        plist,
        cases,
        levels,
        list(metrics),
        series,
        interval,
        master,
        fixed,
        success,
        st["seed"],
    )
