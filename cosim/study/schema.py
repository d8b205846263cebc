"""Study files: TOML data validated against a declared schema, expanded into cases.

A study names a base scene, the parameters to vary (any scene key, as a grid,
an explicit case list or a Latin hypercube), the metrics to keep, optional
decimated time series and the master settings.  Unknown keys, parameters that
are not keys of the base scene, empty ranges, unit mismatches and the like are
one-line :class:`~cosim.errors.InputError` s naming the study file and the key.
Parameter keys are checked by applying them to the base scene and validating
it (:func:`cosim.config.scene.load`) and the parameter sets of its parts; a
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

from cosim.config import params
from cosim.config import scene as scene_mod
from cosim.core import quantities
from cosim.core.schema import Field, validate
from cosim.errors import InputError
from cosim.master import ALGORITHMS
from cosim.units import INTEGRATORS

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
    "integrator": F("str", choices=INTEGRATORS, required=False),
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
        return _listed_values(source, where, t["values"])
    if form == "lhs":
        return _lhs_bounds(source, where, t)
    return _range_values(source, where, t)


def _listed_values(source: str, where: str, values: Any) -> list[Any]:
    """The ``values`` list of a parameter table, checked to be a non-empty list."""
    if not isinstance(values, list):
        raise InputError(source, f"{where}.values", "expected a list of values")
    if not values:
        raise InputError(source, f"{where}.values", "empty list of values")
    return values


def _lhs_bounds(source: str, where: str, t: dict[str, Any]) -> list[float]:
    """``[low, high]`` of a Latin hypercube parameter, checked (``high > low``, ``low > 0`` for log)."""
    low, high = t.get("low"), t.get("high")
    if low is None or high is None:
        raise InputError(source, where, "expected both low and high")
    if not high > low:
        raise InputError(source, f"{where}.high", f"expected high > low, got low = {low:g}, high = {high:g}")
    if t["spacing"] == "log" and not low > 0:
        raise InputError(source, f"{where}.low", "log spacing needs low > 0")
    return [float(low), float(high)]


def _range_values(source: str, where: str, t: dict[str, Any]) -> list[float]:
    """The levels of a ``start``/``stop`` range with exactly one of ``num`` or ``step``."""
    start, stop, num, step = t.get("start"), t.get("stop"), t.get("num"), t.get("step")
    if start is None or stop is None or (num is None) == (step is None):
        raise InputError(source, where, "a range needs start, stop and exactly one of num or step")
    if num is not None:
        return _num_range(source, where, t["spacing"], start, stop, num)
    return _step_range(source, where, t["spacing"], start, stop, t["step"])


def _num_range(source: str, where: str, spacing: str, start: float, stop: float, num: int) -> list[float]:
    """``num`` levels from ``start`` to ``stop`` (both included), linear or geometric (``log``)."""
    if num == 0:
        raise InputError(source, f"{where}.num", "empty range (num = 0)")
    if spacing == "log":
        if not (start > 0 and stop > 0):
            raise InputError(source, where, "log spacing needs start > 0 and stop > 0")
        return [float(v) for v in np.geomspace(start, stop, num)]
    return [float(v) for v in np.linspace(start, stop, num)]


def _step_range(source: str, where: str, spacing: str, start: float, stop: float, step: float) -> list[float]:
    """``start, start + step, ...`` up to ``stop`` (included within 1e-9 steps); linear spacing only."""
    if spacing == "log":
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


def _check_unit(source: str, where: str, unit: str | None, kind: str) -> None:
    """A table's ``unit``: only for numeric values, and one that :mod:`cosim.core.quantities` parses."""
    if unit is None:
        return
    if kind not in ("number", "vector"):
        raise InputError(source, f"{where}.unit", f"a unit needs numeric values, got {kind} values")
    try:
        quantities.parse(unit)
    except quantities.UnitError as exc:
        raise InputError(source, f"{where}.unit", str(exc)) from None


def _check_key(source: str, where: str, key: str, raw_scene: dict[str, Any], fixed: dict[str, Any]) -> None:
    """The swept ``key`` is not also fixed in ``[overrides]`` and names a part the scene has."""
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


def _si_unit(raw_scene: dict[str, Any], key: str, unit: str | None) -> str:
    """The SI unit of the coordinate of scene key ``key``: its schema field's unit (``1`` for a
    non-numeric field); for a key without a declared field (the key check reports it, no
    conversion meanwhile) the table's ``unit``, else the unit written in the scene file, else ``1``."""
    fld = _field(raw_scene, key)
    if fld is None:
        return unit or _file_unit(raw_scene, key) or "1"
    return fld.unit if fld.kind in ("quantity", "vector", "float", "int") else "1"


def _unit_direction(source: str, where: str, direction: Any, kind: str) -> list[float] | None:
    """The unit vector along a table's ``direction`` (a list of numbers; numeric values only);
    None when there is no direction."""
    if direction is None:
        return None
    if kind != "number" or not isinstance(direction, list) or not all(_is_number(c) for c in direction):
        raise InputError(source, f"{where}.direction", "expected a list of numbers, with numeric values")
    norm = math.sqrt(sum(float(c) ** 2 for c in direction))
    if norm == 0:
        raise InputError(source, f"{where}.direction", "expected a non-zero vector")
    return [float(c) / norm for c in direction]


def _coil_r20(
    source: str,
    where: str,
    key: str,
    kind: str,
    unit: str | None,
    scene_path: Path,
    raw_scene: dict[str, Any],
    fixed: dict[str, Any],
) -> float:
    """R20 [Ohm] of the coil whose voltage a ``derive = "current_at_R20"`` parameter sets.

    Checks that ``key`` is ``parts.COIL.voltage`` of a coil part, that the values are numbers
    and that ``unit`` (default A) is a current; R20 is read from the coil's parameter set with
    the ``[overrides]`` of the study applied."""
    m = re.fullmatch(r"parts\.(\w+)\.voltage", key)
    part = raw_scene.get("parts", {}).get(m.group(1), {}) if m else {}
    if not m or not isinstance(part, dict) or part.get("type") != "coil":
        raise InputError(
            source, f"{where}.derive", "current_at_R20 needs key = 'parts.COIL.voltage' of a coil part"
        )
    if kind != "number":
        raise InputError(source, f"{where}.derive", "current_at_R20 needs numeric values (currents)")
    coil = check_overrides(scene_path, fixed).parts[m.group(1)]
    r20: float = params.load(
        coil["parameters"], "coil", source, f"parts.{m.group(1)}.parameters", overrides=coil["params"]
    ).values["R20"]
    try:
        quantities.to_si(1.0, unit or "A", "A")
    except quantities.UnitError as exc:
        raise InputError(source, f"{where}.unit", f"expected a current: {exc}") from None
    return r20


@dataclass(frozen=True)
class _Conversion:
    """How the raw values of one parameter table (in the table's unit) become scene overrides
    and SI coordinate values (see :meth:`convert`)."""

    source: str
    where: str
    key: str
    kind: str  # number | vector | str | bool
    unit: str | None  # the table's unit
    file_unit: str | None  # the unit written at the key in the scene file
    si_unit: str
    derived_current: bool  # derive = "current_at_R20": the values are currents [A]
    unit_dir: list[float] | None  # the unit vector of ``direction`` (None: no direction)
    r20: float  # [Ohm], for derived_current

    def to_si(self, v: float) -> float:
        """One raw number in SI (from the table's unit, else the scene file's, else SI)."""
        u = self.unit or self.file_unit or self.si_unit
        try:
            return quantities.to_si(float(v), u, self.si_unit)
        except quantities.UnitError as exc:
            raise InputError(self.source, f"{self.where}.unit", f"{self.key}: unit mismatch: {exc}") from None

    def convert(self, values: list[Any]) -> tuple[list[Any], list[Any], list[Any]]:
        """-> (scene overrides, coordinate values, derived coordinate values)."""
        unit = self.unit
        if self.derived_current:
            amps = [quantities.to_si(float(v), unit or "A", "A") for v in values]
            volts = [a * self.r20 for a in amps]
            return [(v, "V") for v in volts], amps, volts
        if self.unit_dir is not None:
            unit_dir = self.unit_dir
            lengths = [self.to_si(v) for v in values]
            return (
                [([float(v) * c for c in unit_dir], unit) for v in values],
                lengths,
                [[x * c for c in unit_dir] for x in lengths],
            )
        if self.kind == "number":
            return [(v, unit) for v in values], [self.to_si(v) for v in values], []
        if self.kind == "vector":
            return (
                [([float(c) for c in v], unit) for v in values],
                [[self.to_si(c) for c in v] for v in values],
                [],
            )
        return list(values), ([int(v) for v in values] if self.kind == "bool" else list(values)), []


def _long_name_and_aux(
    name: str, key: str, t: dict[str, Any], si_unit: str, r20: float, derived: list[Any]
) -> tuple[str, dict[str, Any]]:
    """The parameter's ``long_name`` (the table's, else a default naming the key) and its derived
    coordinate (the scene voltage of a ``current_at_R20`` parameter, the vector of a
    ``direction`` parameter; ``{}`` for neither)."""
    direction = t["direction"]
    if t["derive"] == "current_at_R20":
        default = (
            f"nominal coil current ({key} = current x R20, R20 = {r20:g} Ohm: the steady current at 20 degC)"
        )
        aux = {"key": key, "values": derived, "unit": "V", "long_name": f"scene key {key} (= {name} x R20)"}
    elif direction is not None:
        default = f"length of {key} along [{', '.join(f'{c:g}' for c in direction)}]"
        aux = {"key": key, "values": derived, "unit": si_unit, "long_name": f"scene key {key}"}
    else:
        default, aux = f"scene key {key}", {}
    return t["long_name"] or default, aux


def _check_key_fits(
    source: str,
    where: str,
    key: str,
    overrides: list[Any],
    scene_path: Path,
    raw_scene: dict[str, Any],
    fixed: dict[str, Any],
) -> None:
    """``key`` must be a key of the base scene: apply each distinct override value (with the
    study's ``[overrides]``) and validate the scene; a non-physical value is not an error here
    (that case runs and fails)."""
    seen: set[str] = set()
    scene_name = raw_scene.get("scene", {}).get("name", str(scene_path))
    for value in overrides:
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
    _check_unit(source, where, unit, kind)
    _check_key(source, where, key, raw_scene, fixed)
    si_unit = _si_unit(raw_scene, key, unit)
    unit_dir = _unit_direction(source, where, t["direction"], kind)
    derived_current = t["derive"] == "current_at_R20"
    r20 = 0.0
    if derived_current:
        r20 = _coil_r20(source, where, key, kind, unit, scene_path, raw_scene, fixed)
        si_unit = "A"
    conversion = _Conversion(
        source,
        where,
        key,
        kind,
        unit,
        _file_unit(raw_scene, key),
        si_unit,
        derived_current,
        unit_dir,
        r20,
    )
    overrides, coord, derived = conversion.convert(raw)
    long_name, aux = _long_name_and_aux(name, key, t, si_unit, r20, derived)
    _check_key_fits(source, where, key, conversion.convert(checks)[0], scene_path, raw_scene, fixed)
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


def _read_toml(path: Path, source: str) -> tuple[str, dict[str, Any]]:
    """The text of the study file and its top-level tables, validated against :data:`TOP`."""
    if not path.exists():
        raise InputError(source, "<file>", "study file not found")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "<file>", f"invalid TOML ({exc})") from None
    return text, validate(source, "", data, TOP)


def _base_scene(source: str, path: Path, scene_ref: str) -> tuple[Path, str, dict[str, Any]]:
    """(path, text, raw TOML) of the base scene ``study.scene``: a bundled scene name or a
    ``.toml`` path relative to the study file; the scene must load and validate as it is."""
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
    return scene_path, scene_text, raw_scene


def _master_and_fixed(
    source: str, top: dict[str, Any], scene_path: Path
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(master settings, fixed scene overrides) of a study: the ``[master]`` keys that are set
    (``rtol`` and ``integrator`` move to the fixed overrides as ``master.*`` scene keys) and the
    ``[overrides]`` table, checked by applying them to the base scene."""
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
    return master, fixed


def _check_design(source: str, st: dict[str, Any]) -> None:
    """``study.samples`` and ``study.seed`` are given for, and only for, a Latin hypercube."""
    lhs = st["design"] == "latin_hypercube"
    for k in ("samples", "seed"):
        if lhs and st[k] is None:
            raise InputError(source, f"study.{k}", f"a latin_hypercube design needs '{k}'")
        if not lhs and st[k] is not None:
            raise InputError(source, f"study.{k}", f"'{k}' is only for a latin_hypercube design")


def _parameter_tables(
    source: str, ptable: Any, design: str
) -> tuple[dict[str, dict[str, Any]], dict[str, list[Any]]]:
    """The validated ``[parameters.NAME]`` tables and their raw levels (:func:`_levels`), by name."""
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
    return tables, raws


def _parameters(
    source: str,
    st: dict[str, Any],
    tables: dict[str, dict[str, Any]],
    raws: dict[str, list[Any]],
    scene_path: Path,
    raw_scene: dict[str, Any],
    fixed: dict[str, Any],
) -> list[Parameter]:
    """The swept parameters: their levels (grid, cases) or their Latin hypercube samples
    (``study.samples`` points with seed ``study.seed``, each parameter's key checked at its bounds)."""
    if st["design"] != "latin_hypercube":
        return [
            _parameter(source, n, t, raws[n], raws[n], scene_path, raw_scene, fixed)
            for n, t in tables.items()
        ]
    u = _latin_hypercube(int(st["samples"]), len(tables), int(st["seed"]))
    plist = []
    for j, (n, t) in enumerate(tables.items()):
        bounds = raws[n]
        sampled = _spread(t, bounds[0], bounds[1], u[:, j])
        plist.append(_parameter(source, n, t, sampled, bounds, scene_path, raw_scene, fixed))
    return plist


def _check_swept(source: str, plist: list[Parameter], master: dict[str, Any]) -> None:
    """No scene key swept twice, no ``current_at_R20`` while its coil's R20 is swept, and no
    ``[master]`` setting whose scene key is also swept."""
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


def _case_levels(source: str, st: dict[str, Any], plist: list[Parameter]) -> list[tuple[int, ...]]:
    """Per case, the index of each parameter's level: the grid's product, or case k (cases, LHS)."""
    design = st["design"]
    if design == "grid":
        return list(itertools.product(*(range(len(p.overrides)) for p in plist)))
    if design == "cases":
        lengths = {p.name: len(p.overrides) for p in plist}
        if len(set(lengths.values())) != 1:
            raise InputError(
                source,
                "parameters",
                f"a cases design needs one value per case for each parameter, got {lengths}",
            )
        return [tuple(k for _ in plist) for k in range(len(plist[0].overrides))]
    return [tuple(k for _ in plist) for k in range(int(st["samples"]))]


def _results(source: str, table: Any) -> tuple[list[str], list[str], float | None]:
    """(metrics, time series, sampling interval [s]) of the ``[results]`` table, checked."""
    res = validate(source, "results", table, RESULTS)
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
    return metrics, series, interval


def _success(source: str, table: Any, metrics: list[str]) -> dict[str, dict[str, Any]]:
    """The ``[success]`` criteria by metric (each a kept metric, with ``min``, ``max`` or both)."""
    success: dict[str, dict[str, Any]] = {}
    if not isinstance(table, dict):
        raise InputError(source, "success", "expected a table of metric = { min, max, unit }")
    for metric, crit in table.items():
        c = validate(source, f"success.{metric}", crit, CRITERION)
        if metric not in metrics:
            raise InputError(
                source, f"success.{metric}", f"not a kept metric (metrics: {', '.join(metrics)})"
            )
        if c["min"] is None and c["max"] is None:
            raise InputError(source, f"success.{metric}", "expected min, max or both")
        success[metric] = c
    return success


def load(path: str | Path) -> Study:
    """Load and validate a study file; expand it into cases."""
    path = Path(path)
    source = str(path)
    text, top = _read_toml(path, source)
    st = validate(source, "study", top["study"], STUDY)
    scene_path, scene_text, raw_scene = _base_scene(source, path, st["scene"])
    master, fixed = _master_and_fixed(source, top, scene_path)
    design = st["design"]
    _check_design(source, st)
    tables, raws = _parameter_tables(source, top["parameters"], design)
    plist = _parameters(source, st, tables, raws, scene_path, raw_scene, fixed)
    _check_swept(source, plist, master)
    levels = _case_levels(source, st, plist)
    cases = [{p.key: p.overrides[lvl] for p, lvl in zip(plist, lv, strict=True)} | fixed for lv in levels]
    metrics, series, interval = _results(source, top["results"])
    success = _success(source, top["success"], metrics)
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
