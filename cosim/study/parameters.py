"""One swept parameter of a study: its levels, their unit, and the scene overrides they make.

A parameter table names a scene key and its levels (a list of ``values``, a ``start``/``stop``
range with ``num`` or ``step``, or ``[low, high]`` for a Latin hypercube); :func:`_parameter`
checks the key against the base scene, converts the levels to SI coordinates and to the
overrides each case applies (docs/studies.md).  :mod:`cosim.study.schema` reads the study file.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cosim.config import params
from cosim.config import scene as scene_mod
from cosim.core import limits, quantities
from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts import SCENE_SCHEMAS

DERIVATIONS = ("current_at_R20",)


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
            return SCENE_SCHEMAS.get(str(kind), {}).get(path[2])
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


def raw_levels(source: str, name: str, t: dict[str, Any], design: str) -> list[Any]:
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
    if num > limits.MAX_LEVELS:
        raise InputError(
            source, f"{where}.num", f"expected at most {limits.MAX_LEVELS} levels, got {num:.3g}"
        )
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
    ratio = (stop - start) / step
    if not math.isfinite(ratio) or ratio + 1 > limits.MAX_LEVELS:
        raise InputError(
            source, f"{where}.step", f"expected at most {limits.MAX_LEVELS} levels, got {ratio + 1:.3g}"
        )
    count = math.floor(ratio + 1e-9) + 1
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


def make_parameter(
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


def spread(t: dict[str, Any], low: float, high: float, u: np.ndarray) -> list[float]:
    if t["spacing"] == "log":
        return [float(v) for v in np.exp(np.log(low) + u * (np.log(high) - np.log(low)))]
    return [float(v) for v in low + u * (high - low)]


def latin_hypercube(n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1): one point in each of n equal strata per dimension."""
    rng = np.random.default_rng(seed)
    u = np.empty((n, d))
    for j in range(d):
        u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    return u
