"""Design specifications: TOML data validated against a declared schema (docs/design.md, "The spec").

A spec names the scene it designs for and its parts, the uncertainty region (a box or a list of
target offsets, optionally finger pressures), the design variables with their bounds (magnet
grades and size, coil turns and wire, core size, drive current, optionally a boost-then-hold
current schedule), the coil's core law, the constraints (insulation class over a stated duty,
supply voltage, fingertip mass, outer dimensions, required capture and hold margins),
the objective (one, or a Pareto front of two) and how the result is verified by co-simulation.
Unknown keys, bad units, empty ranges and unknown catalogue entries are one-line
:class:`~cosim.errors.InputError` s naming the file and the key.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from cosim_models.magnetics import CORE_LAWS

from cosim.config import scene as scene_mod
from cosim.core.quantities import UnitError, to_si
from cosim.core.schema import Field, validate
from cosim.design.catalogue import Catalogues, Grade
from cosim.design.catalogue import load as load_catalogues
from cosim.design.driver import RAMP_TIME
from cosim.errors import InputError
from cosim.master import ALGORITHMS

F = Field
OBJECTIVES = ("margin", "mass", "energy")
"""``margin`` is maximised, ``mass`` and ``energy`` minimised."""
VERIFY_DESIGNS = ("grid", "latin_hypercube", "points")
SCHEDULES = ("constant", "boost_hold")
"""``constant``: the current is held for the whole hold; ``boost_hold``: ``current`` for
``boost_time``, then ``hold_current`` for the rest of the hold (docs/design.md, "Current schedule")."""
SCHEDULE_VARIABLES = {"hold_current": "A", "boost_time": "s"}
"""The design variables a ``boost_hold`` schedule adds (name: SI unit)."""
VARIABLES = {  # name: SI unit
    "magnet_diameter": "m",
    "magnet_height": "m",
    "turns": "1",
    "wire_diameter": "m",
    "core_diameter": "m",
    "core_length": "m",
    "current": "A",
}

HOLD_MARGIN = 2.0
"""Default ``constraints.hold_margin``: the hold current's pull at contact must move the tip by
three times the path length (λ(L) >= 3).  Measured on the guidance scene with two soft-iron
designs (docs/design.md, "Current schedule"): the tip slid off the target at λ(L) = 1.2 and
2.0, and stayed at 1.9 and 2.7 (the static criterion's λ(L) > 1 is not enough: the tip's
rotation and the finger's restoring force across the path are outside it)."""

TOP = {
    "design": F("table"),
    "region": F("table"),
    "variables": F("table"),
    "constraints": F("table"),
    "objective": F("table"),
    "verify": F("table", required=False, default={}),
}
DESIGN = {
    "name": F("str"),
    "description": F("str", required=False, default=""),
    "scene": F("str", doc="a bundled scene name or a scene .toml path (relative to the spec)"),
    "finger": F("str", required=False, default="finger"),
    "coil": F("str", required=False, default="coil"),
    "magnet": F("str", required=False, default="target"),
    "core_law": F(
        "str",
        choices=CORE_LAWS,
        required=False,
        doc="the coil's core law of the criterion and the designed scene (default: the scene coil's)",
    ),
}
REGION = {
    "offset_low": F("vector", "m", required=False, doc="corner of the offset box"),
    "offset_high": F("vector", "m", required=False, doc="opposite corner of the offset box"),
    "samples": F("int", check="positive", required=False, default=3, doc="NLP points per box axis"),
    "offsets": F("any", required=False, doc="{ value = [[x, y, z], ...], unit = ... }"),
    "pressures": F("any", required=False, doc="{ value = [p, ...], unit = ... } finger pressures"),
    "masses": F(
        "any", required=False, doc="{ value = [m, ...], unit = ... } object masses (movable objects only)"
    ),
}
VARIABLE_TABLE = {"min": F("float"), "max": F("float"), "unit": F("str", required=False, default="")}
VARIABLES_TOP = {
    "grades": F("list", doc="magnet grades of models/catalogues/magnet_grades.toml"),
    "magnet_size": F("str", choices=("continuous", "catalogue"), required=False, default="continuous"),
    "wire": F("str", choices=("continuous", "catalogue"), required=False, default="catalogue"),
    "schedule": F("str", choices=SCHEDULES, required=False, default="constant"),
    **{name: F("table") for name in VARIABLES},
    **{name: F("table", required=False) for name in SCHEDULE_VARIABLES},
}
CONSTRAINTS = {
    "insulation_class": F("str", doc="a class of models/catalogues/insulation_classes.toml"),
    "hold": F("quantity", "s", "positive", doc="the hold time at the drive current"),
    "duty": F("float", check="unit_interval", required=False, default=1.0),
    "supply_voltage": F("quantity", "V", "positive"),
    "fingertip_mass": F("quantity", "kg", "positive", doc="largest coil mass at the fingertip"),
    "outer_diameter": F("quantity", "m", "positive", doc="largest coil outer diameter"),
    "length": F("quantity", "m", "positive", doc="largest coil length"),
    "margin": F("float", required=False, default=0.0, doc="required worst-case capture margin"),
    "hold_margin": F(
        "float",
        check="nonnegative",
        required=False,
        default=HOLD_MARGIN,
        doc="required hold margin of a boost_hold schedule at contact (docs/design.md)",
    ),
}
OBJECTIVE = {
    "optimise": F("str", choices=OBJECTIVES, required=False),
    "pareto": F("list", required=False, doc="two objectives"),
    "points": F("int", check="positive", required=False, default=6),
}
VERIFY = {
    "design": F("str", choices=VERIFY_DESIGNS, required=False, default="grid"),
    "samples": F("int", check="positive", required=False, default=2),
    "seed": F("int", check="nonnegative", required=False, default=1),
    "stop_time": F("quantity", "s", "positive", required=False),
    "workers": F("int", check="positive", required=False),
    "agreement": F("float", check="unit_interval", required=False, default=0.8),
    "algorithm": F(
        "str",
        choices=ALGORITHMS,
        required=False,
        default="gauss-seidel",
        doc="master algorithm of the verification runs (default: the FMU co-simulation, Gauss-Seidel)",
    ),
    "baseline": F("bool", required=False, default=True, doc="also the paper design's capture box"),
    "predict_margin": F(
        "float",
        check="nonnegative",
        required=False,
        default=0.0,
        doc="a point is predicted to close when its margin is at least this (a safety margin)",
    ),
}


@dataclass(frozen=True)
class Spec:
    """A validated design spec (SI values)."""

    source: str
    text: str
    name: str
    description: str
    scene: scene_mod.Scene
    scene_path: Path
    finger: str
    coil: str
    magnet: str
    offsets: np.ndarray  # (n, 3) [m]: the NLP's sample points of the region
    box: tuple[np.ndarray, np.ndarray] | None  # the region's corners [m], or None for a point list
    pressures: tuple[float, ...]  # [Pa]
    grades: tuple[Grade, ...]
    magnet_size: str
    wire: str
    bounds: dict[str, tuple[float, float]]  # SI (the schedule's variables too, with boost_hold)
    constraints: dict[str, Any]
    objective: str | None
    pareto: tuple[str, str] | None
    points: int
    verify: dict[str, Any]
    catalogues: Catalogues = field(repr=False)
    schedule: str = "constant"
    core_law: str = "paper"
    kind: str = "capture"  # "capture" (a coil on a finger) or "lift" (a plate under a fixed coil)
    plate: str = ""  # the movable object of a lift design
    masses: tuple[float, ...] = ()  # [kg] the object masses of a lift design's region

    @property
    def variables(self) -> tuple[str, ...]:
        """The continuous design variables, in the NLP's order."""
        return tuple(VARIABLES) + (tuple(SCHEDULE_VARIABLES) if self.schedule == "boost_hold" else ())

    @property
    def temperature_limit(self) -> float:
        """The insulation class limit [K]."""
        return float(self.catalogues.classes[self.constraints["insulation_class"]])


def _read(path: Path) -> tuple[str, dict[str, Any]]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(str(path), "<file>", f"a readable design spec ({exc.strerror})") from None
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(path), "<file>", f"valid TOML ({exc})") from None


def _quantity_list(source: str, key: str, raw: Any, unit: str, width: int) -> np.ndarray:
    """``{ value = [...], unit = ... }`` of numbers (width 0) or of lists of ``width`` numbers."""
    if not isinstance(raw, dict) or set(raw) - {"value", "unit"} or not isinstance(raw.get("value"), list):
        raise InputError(source, key, f'a table {{ value = [...], unit = "{unit}" }}')
    rows = raw["value"]
    ok = rows and all(
        (isinstance(r, list) and len(r) == width and all(isinstance(x, (int, float)) for x in r))
        if width
        else isinstance(r, (int, float))
        for r in rows
    )
    if not ok:
        what = f"lists of {width} numbers" if width else "numbers"
        raise InputError(source, key, f"a non-empty list of {what}")
    try:
        arr = np.array(rows, dtype=float)
        return np.vectorize(lambda x: to_si(float(x), str(raw.get("unit", "")), unit))(arr)
    except UnitError as exc:
        raise InputError(source, f"{key}.unit", f"unit mismatch: {exc}") from None


def _region(source: str, raw: Any, scene: scene_mod.Scene, finger: str) -> tuple[Any, ...]:
    reg = validate(source, "region", raw, REGION)
    if reg["masses"] is not None:  # only an object that moves has a mass that matters
        raise InputError(
            source,
            "region.masses",
            "an object-mass range needs a design scene whose magnet rides on a movable object (a plate "
            f"part); scene '{scene.name}' has a fixed target (its mass plays no part)",
        )
    has_box = reg["offset_low"] is not None or reg["offset_high"] is not None
    if has_box == (reg["offsets"] is not None):
        raise InputError(source, "region", "either offset_low and offset_high (a box) or offsets (a list)")
    box = None
    if has_box:
        if reg["offset_low"] is None or reg["offset_high"] is None:
            raise InputError(source, "region.offset_high", "both corners of the box")
        lo, hi = np.asarray(reg["offset_low"]), np.asarray(reg["offset_high"])
        if np.any(hi < lo):
            raise InputError(source, "region.offset_high", "at least offset_low in every component")
        box = (lo, hi)
        n = reg["samples"]
        axes = [np.linspace(lo[c], hi[c], n if hi[c] > lo[c] else 1) for c in range(3)]
        offsets = np.array(list(itertools.product(*axes)))
    else:
        offsets = _quantity_list(source, "region.offsets", reg["offsets"], "m", 3)
    if np.any(np.linalg.norm(offsets, axis=1) == 0):
        raise InputError(source, "region", "offsets away from the fingertip (a zero offset is contact)")
    if reg["pressures"] is None:
        pressures: tuple[float, ...] = (float(scene.parts[finger]["pressure"]),)
    else:
        p = _quantity_list(source, "region.pressures", reg["pressures"], "Pa", 0)
        if np.any(p < 0):
            raise InputError(source, "region.pressures", "non-negative pressures")
        pressures = tuple(float(x) for x in p)
    return offsets, box, pressures


def _lift_region(source: str, raw: Any) -> tuple[float, ...]:
    """The region of a lift design: object masses only (the gap is the scene's)."""
    reg = validate(source, "region", raw, REGION)
    for key in ("offset_low", "offset_high", "offsets", "pressures"):
        if reg[key] is not None:
            raise InputError(source, f"region.{key}", "not for a lift design (its region is masses = {...})")
    if reg["masses"] is None:
        raise InputError(source, "region.masses", 'missing: the object masses { value = [...], unit = "g" }')
    masses = _quantity_list(source, "region.masses", reg["masses"], "kg", 0)
    if np.any(masses <= 0):
        raise InputError(source, "region.masses", "positive masses")
    return tuple(float(m) for m in masses)


def _lift_parts(source: str, sc: scene_mod.Scene, d: dict[str, Any]) -> str:
    """The plate of a lift design (its magnet rides on a plate below a fixed coil); one line on error."""
    coil, magnet = sc.parts.get(d["coil"]), sc.parts.get(d["magnet"])
    if coil is None or coil["type"] != "coil":
        have = ", ".join(n for n, p in sc.parts.items() if p["type"] == "coil") or "none"
        raise InputError(source, "design.coil", f"a coil part of scene '{sc.name}' (has: {have})")
    if magnet is None or magnet["type"] != "permanent_magnet":
        have = ", ".join(n for n, p in sc.parts.items() if p["type"] == "permanent_magnet") or "none"
        raise InputError(
            source, "design.magnet", f"a permanent_magnet part of scene '{sc.name}' (has: {have})"
        )
    plate = magnet["mount"]
    if sc.parts[plate]["below"] != d["coil"]:
        raise InputError(
            source, "design.coil", f"the coil above plate '{plate}' ({sc.parts[plate]['below']})"
        )
    return str(plate)


def _bounds(source: str, name: str, raw: Any) -> tuple[float, float]:
    key = f"variables.{name}"
    t = validate(source, key, raw, VARIABLE_TABLE)
    unit = {**VARIABLES, **SCHEDULE_VARIABLES}[name]
    try:
        lo, hi = (to_si(float(t[b]), t["unit"] or unit, unit) for b in ("min", "max"))
    except UnitError as exc:
        raise InputError(source, f"{key}.unit", f"unit mismatch: {exc}") from None
    if not 0 < lo <= hi:
        raise InputError(source, f"{key}.max", f"0 < min <= max, got [{t['min']}, {t['max']}]")
    return lo, hi


def _parts(source: str, sc: scene_mod.Scene, d: dict[str, Any]) -> None:
    for key, kind in (("finger", "finger"), ("coil", "coil"), ("magnet", "permanent_magnet")):
        part = sc.parts.get(d[key])
        if part is None or part["type"] != kind:
            have = ", ".join(n for n, p in sc.parts.items() if p["type"] == kind) or "none"
            raise InputError(source, f"design.{key}", f"a {kind} part of scene '{sc.name}' (has: {have})")
    if sc.parts[d["coil"]]["mount"] != d["finger"]:
        raise InputError(source, "design.coil", f"a coil mounted on finger '{d['finger']}'")
    if sc.parts[d["magnet"]]["offset_from"] != d["coil"]:
        raise InputError(source, "design.magnet", f"a magnet placed by offset_from = '{d['coil']}'")


def _schedule_bounds(
    source: str, var: dict[str, Any], cons: dict[str, Any]
) -> dict[str, tuple[float, float]]:
    """The bounds of the schedule's variables: required with ``boost_hold``, refused without; the
    boost must end within the hold."""
    if var["schedule"] != "boost_hold":
        for name in SCHEDULE_VARIABLES:
            if var[name] is not None:
                raise InputError(source, f"variables.{name}", 'only with schedule = "boost_hold"')
        return {}
    out = {}
    for name, unit in SCHEDULE_VARIABLES.items():
        if var[name] is None:
            raise InputError(
                source,
                f"variables.{name}",
                f'missing required key for schedule = "boost_hold" (a {{ min, max, unit }} table in [{unit}])',
            )
        out[name] = _bounds(source, name, var[name])
    if out["boost_time"][1] + RAMP_TIME >= cons["hold"]:
        raise InputError(
            source,
            "variables.boost_time.max",
            f"a boost and its {RAMP_TIME * 1e3:g} ms ramp shorter than constraints.hold ({cons['hold']:g} s)",
        )
    return out


def _objective(source: str, raw: Any) -> tuple[str | None, tuple[str, str] | None, int]:
    obj = validate(source, "objective", raw, OBJECTIVE)
    if (obj["optimise"] is None) == (obj["pareto"] is None):
        raise InputError(source, "objective", "either optimise = OBJECTIVE or pareto = [A, B]")
    pareto = None
    if obj["pareto"] is not None:
        pair = obj["pareto"]
        if len(pair) != 2 or pair[0] == pair[1] or not set(pair) <= set(OBJECTIVES):
            raise InputError(
                source, "objective.pareto", f"two different objectives of {', '.join(OBJECTIVES)}"
            )
        pareto = (pair[0], pair[1])
    return obj["optimise"], pareto, int(obj["points"])


def load(path: str | Path) -> Spec:
    """Read and validate the design spec ``path``."""
    path = Path(path)
    source = str(path)
    text, raw = _read(path)
    top = validate(source, "", raw, TOP)
    d = validate(source, "design", top["design"], DESIGN)
    scene_ref = d["scene"]
    local = (path.parent / scene_ref).resolve()
    scene_path = local if scene_ref.endswith(".toml") and local.exists() else scene_mod.resolve(scene_ref)
    sc = scene_mod.load(scene_path)
    magnet = sc.parts.get(d["magnet"], {})
    lift = magnet.get("type") == "permanent_magnet" and bool(magnet.get("mount"))
    plate = ""
    masses: tuple[float, ...] = ()
    if lift:  # the magnet rides on a plate: design the coil and magnet that lift it (docs/design.md)
        plate = _lift_parts(source, sc, d)
        masses = _lift_region(source, top["region"])
        offsets, box, pressures = np.zeros((0, 3)), None, ()
    else:
        _parts(source, sc, d)
        offsets, box, pressures = _region(source, top["region"], sc, d["finger"])
    cats = load_catalogues()
    var = validate(source, "variables", top["variables"], VARIABLES_TOP)
    unknown = [g for g in var["grades"] if g not in cats.grades]
    if unknown or not var["grades"]:
        raise InputError(source, "variables.grades", f"grades of the catalogue ({', '.join(cats.grades)})")
    bounds = {name: _bounds(source, name, var[name]) for name in VARIABLES}
    cons = validate(source, "constraints", top["constraints"], CONSTRAINTS)
    bounds |= _schedule_bounds(source, var, cons)
    if cons["insulation_class"] not in cats.classes:
        raise InputError(
            source, "constraints.insulation_class", f"one of {', '.join(cats.classes)} (IEC 60085)"
        )
    if cons["duty"] <= 0:
        raise InputError(source, "constraints.duty", "a duty cycle in (0, 1]")
    objective, pareto, points = _objective(source, top["objective"])
    verify = validate(source, "verify", top["verify"], VERIFY)
    return Spec(
        source=source,
        text=text,
        name=d["name"],
        description=d["description"],
        scene=sc,
        scene_path=scene_path,
        finger=d["finger"],
        coil=d["coil"],
        magnet=d["magnet"],
        offsets=offsets,
        box=box,
        pressures=pressures,
        grades=tuple(cats.grades[g] for g in var["grades"]),
        magnet_size=var["magnet_size"],
        wire=var["wire"],
        bounds=bounds,
        constraints=cons,
        objective=objective,
        pareto=pareto,
        points=points,
        verify=verify,
        catalogues=cats,
        schedule=var["schedule"],
        core_law=d["core_law"] or sc.parts[d["coil"]].get("core_law", "paper"),
        kind="lift" if lift else "capture",
        plate=plate,
        masses=masses,
    )
