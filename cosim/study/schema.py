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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.config import scene as scene_mod
from cosim.core import limits
from cosim.core.schema import Field, validate
from cosim.errors import InputError
from cosim.master import ALGORITHMS
from cosim.study.parameters import (
    DERIVATIONS,
    Parameter,
    check_overrides,
    latin_hypercube,
    make_parameter,
    raw_levels,
    spread,
)
from cosim.units import INTEGRATORS

F = Field
DESIGNS = ("grid", "cases", "latin_hypercube")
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


def _read_toml(path: Path, source: str) -> tuple[str, dict[str, Any]]:
    """The text of the study file and its top-level tables, validated against :data:`TOP`."""
    text = limits.read_text(path, "study file")
    data = limits.parse_toml(text, source)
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
    try:
        scene_text = limits.read_text(scene_path, "scene file")
        raw_scene = limits.parse_toml(scene_text, str(scene_path))
        check_overrides(scene_path, {})
    except InputError as exc:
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
        raws[n] = raw_levels(source, n, tables[n], design)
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
            make_parameter(source, n, t, raws[n], raws[n], scene_path, raw_scene, fixed)
            for n, t in tables.items()
        ]
    u = latin_hypercube(int(st["samples"]), len(tables), int(st["seed"]))
    plist = []
    for j, (n, t) in enumerate(tables.items()):
        bounds = raws[n]
        sampled = spread(t, bounds[0], bounds[1], u[:, j])
        plist.append(make_parameter(source, n, t, sampled, bounds, scene_path, raw_scene, fixed))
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


def _case_levels(
    source: str, st: dict[str, Any], plist: list[Parameter], allow_large: bool = False
) -> list[tuple[int, ...]]:
    """Per case, the index of each parameter's level: the grid's product, or case k (cases, LHS)."""
    design = st["design"]
    if design == "grid":
        limits.check_cases(math.prod(len(p.overrides) for p in plist), source, allow_large)
        return list(itertools.product(*(range(len(p.overrides)) for p in plist)))
    if design == "cases":
        lengths = {p.name: len(p.overrides) for p in plist}
        if len(set(lengths.values())) != 1:
            raise InputError(
                source,
                "parameters",
                f"a cases design needs one value per case for each parameter, got {lengths}",
            )
        limits.check_cases(len(plist[0].overrides), source, allow_large)
        return [tuple(k for _ in plist) for k in range(len(plist[0].overrides))]
    limits.check_cases(int(st["samples"]), source, allow_large)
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


def load(path: str | Path, allow_large: bool = False) -> Study:
    """Load and validate a study file; expand it into cases (at most
    :data:`cosim.core.limits.MAX_CASES` unless ``allow_large``)."""
    path = Path(path)
    source = str(path)
    text, top = _read_toml(path, source)
    st = validate(source, "study", top["study"], STUDY)
    scene_path, scene_text, raw_scene = _base_scene(source, path, st["scene"])
    master, fixed = _master_and_fixed(source, top, scene_path)
    design = st["design"]
    _check_design(source, st)
    tables, raws = _parameter_tables(source, top["parameters"], design)
    if design == "grid":  # the count before any level is converted or checked
        limits.check_cases(math.prod(len(r) for r in raws.values()), source, allow_large)
    elif design == "latin_hypercube":
        limits.check_cases(int(st["samples"]), source, allow_large)
    plist = _parameters(source, st, tables, raws, scene_path, raw_scene, fixed)
    _check_swept(source, plist, master)
    levels = _case_levels(source, st, plist, allow_large)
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
