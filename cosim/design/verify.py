"""Verification by co-simulation (docs/design.md, "Verification"): a design becomes a scene that
``cosim run`` takes as is and a parameter set per part; its points of the region run through
the study runner (:func:`cosim.study.runner.study`: process pool or Dask); a design is verified
only where the co-simulation agrees.

A point *succeeds in co-simulation* when the fingertip reaches the target within the stop time
and the winding stays below its class limit (the study's ``success``); it is *predicted* to
succeed when its capture margin is at least ``verify.predict_margin`` (default 0; with a
``boost_hold`` schedule the smaller of the capture margin and the hold margin above its
requirement; :mod:`cosim.design.criterion`).  A scheduled design must also still touch the
target at the stop time (``final_gap <= 0``), after its boost, and it runs behind the driver FMU
of :mod:`cosim.design.driver` (the coil's ``drive = "connected"``).
"""

from __future__ import annotations

import copy
import itertools
import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim.design import criterion as crit
from cosim.design import driver
from cosim.design import optimise as opt
from cosim.design.spec import Spec
from cosim.study import runner

METRICS = ("contact_time", "final_gap", "peak_coil_temperature", "min_temperature_margin")
DRIVER = "driver"
"""The part name of a scheduled design's driver FMU (:mod:`cosim.design.driver`)."""


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float, np.floating, np.integer)):
        return repr(float(x)) if isinstance(x, (float, np.floating)) else str(int(x))
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(e) for e in x) + "]"
    if isinstance(x, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml_value(v)}" for k, v in x.items()) + " }"
    raise TypeError(f"cannot write {type(x).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else json.dumps(k)


def to_toml(data: dict[str, Any], header: str = "") -> str:
    """A scene-like dict as TOML: top-level tables as sections, ``parts`` as ``[parts.NAME]``,
    lists of tables as ``[[NAME]]``, nested values inline."""
    lines = [f"# {h}" for h in header.splitlines()] + ([""] if header else [])
    for name, value in data.items():
        if name == "parts":
            for part, table in value.items():
                lines += [
                    f"[parts.{_key(part)}]",
                    *(f"{_key(k)} = {_toml_value(v)}" for k, v in table.items()),
                    "",
                ]
        elif isinstance(value, list) and value and all(isinstance(e, dict) for e in value):
            for table in value:
                lines += [f"[[{_key(name)}]]", *(f"{_key(k)} = {_toml_value(v)}" for k, v in table.items())]
            lines.append("")
        elif isinstance(value, dict):
            lines += [f"[{_key(name)}]", *(f"{_key(k)} = {_toml_value(v)}" for k, v in value.items()), ""]
        else:
            lines.insert(0, f"{_key(name)} = {_toml_value(value)}")
    return "\n".join(lines)


def _q(value: float, unit: str) -> dict[str, Any]:
    return {"value": float(value), "unit": unit}


def coil_values(spec: Spec, c: opt.Candidate) -> dict[str, tuple[float, str]]:
    """The coil parameter-set values of design ``c`` (SI value, unit) from the winding formulas."""
    m = c.metrics
    props = opt.properties(spec, opt.coil_constants(spec), c.values(), c.grade, c.wire_overall)
    return {
        "R20": (m["R20"], "Ohm"),
        "L": (m["L"], "H"),
        "C_th": (m["C_th"], "J/K"),
        "R_th": (m["R_th"], "K/W"),
        "T_limit": (spec.temperature_limit, "K"),
        "turns": (c.turns, "1"),
        "area": (float(props["area"]), "m2"),
        "core_volume": (float(props["core_volume"]), "m3"),
        "core_current_scale": (float(props["core_current_scale"]), "A"),
        "mass": (m["mass"], "kg"),
        "length": (c.core_length, "m"),
        "diameter": (m["outer_diameter"], "m"),
        "contact_radius": (0.5 * c.core_length, "m"),
    }


def magnet_values(c: opt.Candidate) -> dict[str, tuple[float, str]]:
    """The permanent-magnet parameter-set values of design ``c`` (the grade's minimum remanence)."""
    return {
        "remanence": (c.grade.remanence_min, "T"),
        "diameter": (c.magnet_diameter, "m"),
        "height": (c.magnet_height, "m"),
        "mass": (c.metrics["magnet_mass"], "kg"),
        "contact_radius": (0.5 * c.magnet_height, "m"),
    }


def scene_dict(spec: Spec, c: opt.Candidate | None, name: str) -> dict[str, Any]:
    """The spec's scene with design ``c`` (None: the scene unchanged): the coil behind a current
    driver at the design current with the supply as its ceiling, the coil's and the magnet's
    parameter-set values as ``params`` overrides of the scene's own sets (overrides are set at
    FMU instantiation, so a design never rebuilds an FMU)."""
    raw = copy.deepcopy(spec.scene.raw)
    raw["scene"]["name"] = name
    coil = raw["parts"][spec.coil]
    if spec.core_law != "paper" or "core_law" in coil:
        coil["core_law"] = spec.core_law
    if c is None:
        return raw
    coil.pop("voltage", None)
    if c.hold_current is not None and c.boost_time is not None:  # the schedule's connected driver
        for key in ("current", "voltage_max", "driver", "driver_bandwidth"):
            coil.pop(key, None)
        coil["drive"] = "connected"
        part, connections = driver.scene_parts(
            spec.coil, c.current, c.hold_current, c.boost_time, spec.constraints["supply_voltage"]
        )
        raw["parts"][DRIVER] = part
        raw["connections"] = [*raw.get("connections", []), *connections]
        master = raw.setdefault("master", {})
        master["algorithm"] = spec.verify["algorithm"]  # an FMU co-simulation part: no monolithic run
        master["order"] = [DRIVER, *[u for u in master.get("order", []) if u != DRIVER]]
    else:
        coil["drive"] = "current"
        coil["current"] = _q(c.current, "A")
        coil["voltage_max"] = _q(spec.constraints["supply_voltage"], "V")
    coil["params"] = {k: _q(v, u) for k, (v, u) in coil_values(spec, c).items()}
    raw["parts"][spec.magnet]["params"] = {k: _q(v, u) for k, (v, u) in magnet_values(c).items()}
    if spec.kind == "lift":  # the scene carries the heaviest object of the region
        plate = raw["parts"][spec.plate]
        plate["params"] = {**plate.get("params", {}), "mass": _q(max(spec.masses), "kg")}
    raw["scene"]["description"] = (
        f"{spec.scene.scene['description']} Designed by cosim design ({spec.name}): {describe(c)}."
    )
    return raw


def describe(c: opt.Candidate) -> str:
    """One line: the magnet, the winding, the core and the current (or its schedule)."""
    drive = f"{c.current:.3g} A"
    if c.hold_current is not None and c.boost_time is not None:
        drive = f"{c.current:.3g} A for {c.boost_time * 1e3:.3g} ms, then {c.hold_current:.3g} A"
    return (
        f"{c.grade.name} magnet {c.magnet_diameter * 1e3:.3g} x {c.magnet_height * 1e3:.3g} mm; "
        f"{c.turns:.0f} turns of {c.wire_diameter * 1e3:.3g} mm wire on a "
        f"{c.core_diameter * 1e3:.3g} x {c.core_length * 1e3:.3g} mm core; {drive}"
    )


def parameter_set_text(
    description: str, values: dict[str, tuple[float, str]], sources: dict[str, str]
) -> str:
    """A parameter file (``cosim.config.params`` format): every value with its unit and source."""
    lines = [f"description = {json.dumps(description)}", "", "[values]"]
    for k, (v, u) in values.items():
        lines.append(
            f"{k} = {{ value = {float(v)!r}, unit = {json.dumps(u)}, source = {json.dumps(sources[k])} }}"
        )
    return "\n".join(lines) + "\n"


COIL_SOURCES = {
    "R20": "cosim design: R20 = rho20 l / (pi d_w^2/4), l = N pi (d_c + 2 t_b + t_w) (models/winding.py)",
    "L": "cosim design: L = mu_app mu0 N^2 S / l_c (models/winding.py; mu_app an estimate)",
    "C_th": "cosim design: m_Cu c_Cu + m_Fe c_Fe (models/winding.py)",
    "R_th": "cosim design: 1 / (h A_s), h an estimate (models/winding.py)",
    "T_limit": "insulation class of the design spec (IEC 60085)",
    "turns": "cosim design: design variable (rounded to an integer)",
    "area": "cosim design: core cross-section pi d_c^2/4",
    "core_volume": "cosim design: core volume pi d_c^2/4 l_c",
    "core_current_scale": "cosim design: i_ref,0 (N_0/N)(l_c/l_0), scaled from the paper coil's estimate (models/winding.py)",
    "mass": "cosim design: copper plus core mass (models/winding.py)",
    "length": "cosim design: the core length (the winding has the core's length)",
    "diameter": "cosim design: outer diameter d_c + 2 t_b + 2 t_w (models/winding.py)",
    "contact_radius": "cosim design: half the core length (axial contact of the pole face)",
}


def magnet_sources(c: opt.Candidate) -> dict[str, str]:
    src = f"cosim design: grade {c.grade.name}, minimum remanence ({c.grade.source})"
    return {
        "remanence": src,
        "diameter": "cosim design: design variable",
        "height": "cosim design: design variable",
        "mass": f"cosim design: density {c.grade.density:g} kg/m3 x volume",
        "contact_radius": "cosim design: half the height (axial contact of the pole face)",
    }


@dataclass(frozen=True)
class Points:
    """Verification points: target offsets (n, 3) [m] and finger pressures (n,) [Pa]; for a lift
    design the object masses (n,) [kg] (offsets zero, pressures NaN)."""

    offsets: np.ndarray
    pressures: np.ndarray
    masses: np.ndarray | None = None


def verification_points(spec: Spec, box: tuple[np.ndarray, np.ndarray] | None = None) -> Points:
    """The points of the region the co-simulation checks: a grid of ``samples`` per axis, a Latin
    hypercube of ``samples`` points or the NLP's own points (``verify.design``), times every
    pressure.  ``box`` replaces the spec's box (the baseline's capture boxes)."""
    ver = spec.verify
    if spec.kind == "lift":  # the region's own masses
        m = np.asarray(spec.masses, dtype=float)
        return Points(np.zeros((len(m), 3)), np.full(len(m), np.nan), m)
    box = box if box is not None else spec.box
    if box is None or ver["design"] == "points":
        offsets = spec.offsets if box is None or box is spec.box else _grid(box, 2)
    elif ver["design"] == "grid":
        offsets = _grid(box, ver["samples"])
    else:
        rng = np.random.default_rng(ver["seed"])
        n = ver["samples"]
        strata = np.array([rng.permutation(n) for _ in range(3)]).T  # (n, 3)
        frac = (strata + rng.random((n, 3))) / n
        offsets = box[0] + frac * (box[1] - box[0])
    pairs = list(itertools.product(range(len(spec.pressures)), range(len(offsets))))
    return Points(
        offsets=np.array([offsets[j] for _, j in pairs]),
        pressures=np.array([spec.pressures[k] for k, _ in pairs]),
    )


def _grid(box: tuple[np.ndarray, np.ndarray], n: int) -> np.ndarray:
    lo, hi = box
    axes = [np.linspace(lo[c], hi[c], n if hi[c] > lo[c] else 1) for c in range(3)]
    return np.array(list(itertools.product(*axes)))


def predicted_margins(spec: Spec, c: opt.Candidate | None, points: Points) -> np.ndarray:
    """(n,) capture margins of design ``c`` at ``points`` (None: the scene's own parts)."""
    p = opt.properties(spec, opt.coil_constants(spec), c.values(), c.grade, c.wire_overall) if c else None
    if p is None:
        p = baseline_properties(spec)
    if points.masses is not None:  # lift: min over nothing but its own mass
        lift = crit.lift_setup(spec.scene, spec.coil, spec.plate)
        x = c.values() if c else {"current": p["current"], "turns": p["turns"]}
        pull = float(crit.lift_pull(lift, x["current"], x["turns"], p["m_coil"], p["m_target"], p["contact"]))
        return np.array([pull / (m * lift.gravity) - 1.0 for m in points.masses])
    out = np.empty(len(points.pressures))
    for k, (o, pr) in enumerate(zip(points.offsets, points.pressures, strict=True)):
        state = opt.tip_states(spec, float(p["mass"]))[list(spec.pressures).index(float(pr))]
        out[k] = opt.point_margins(spec, [state], o[None, :], p)[0, 0]
    return out


def baseline_properties(spec: Spec) -> dict[str, float]:
    """Moments, mass and contact distance of the scene's own coil and magnet (its parameter sets)."""
    from cosim_models import magnetics as mag

    from cosim.config import params as params_mod

    sc = spec.scene
    cp = sc.parts[spec.coil]
    mp = sc.parts[spec.magnet]
    coil = params_mod.load(
        cp["parameters"], "coil", sc.source, f"parts.{spec.coil}.parameters", cp["params"]
    ).values
    magnet = params_mod.load(
        mp["parameters"], "permanent_magnet", sc.source, f"parts.{spec.magnet}.parameters", mp["params"]
    ).values
    if cp["drive"] == "current":
        current = float(cp["current"])
    else:
        current = float(cp["voltage"]) / coil["R20"]
    m_coil = mag.coil_moment(current, coil, spec.core_law)
    m_target = mag.permanent_magnet_moment(
        magnet["remanence"], mag.cylinder_volume(magnet["diameter"], magnet["height"])
    )
    return {
        "m_coil": float(m_coil),
        "m_target": float(m_target),
        "mass": coil["mass"],
        "contact": coil["contact_radius"] + magnet["contact_radius"],
        "current": current,
        "turns": coil["turns"],
    }


def study_text(spec: Spec, scene_file: str, points: Points, label: str, stop_time: float) -> str:
    """A ``cases`` study of the design's scene over ``points`` (docs/studies.md)."""
    lines = [
        "# Written by cosim design: co-simulation of a design over its verification points.",
        "[study]",
        f'name = "{spec.name}_{label}"',
        f"scene = {json.dumps(scene_file)}",
        'design = "cases"',
        "",
        "[master]",
        f'stop_time = {{ value = {stop_time!r}, unit = "s" }}',
        f"algorithm = {json.dumps(spec.verify['algorithm'])}",
        "",
    ]
    if points.masses is not None:  # lift: the plate's mass
        lines += [
            "[parameters.mass]",
            f'key = "parts.{spec.plate}.params.mass"',
            "values = " + _toml_value([float(m) * 1e3 for m in points.masses]),
            'unit = "g"',
            "",
        ]
    else:
        lines += [
            "[parameters.offset]",
            f'key = "parts.{spec.magnet}.offset"',
            "values = " + _toml_value([[float(x) * 1e3 for x in o] for o in points.offsets]),
            'unit = "mm"',
            "",
        ]
    if len(spec.pressures) > 1:
        lines += [
            "[parameters.pressure]",
            f'key = "parts.{spec.finger}.pressure"',
            "values = " + _toml_value([float(p) for p in points.pressures]),
            'unit = "Pa"',
            "",
        ]
    lift = points.masses is not None
    lines += [
        "[results]",
        "metrics = " + _toml_value([*METRICS, "lift"] if lift else list(METRICS)),
        "",
        "[success]",
        f'contact_time = {{ max = {stop_time!r}, unit = "s" }}',
        'min_temperature_margin = { min = 0, unit = "K" }',
    ]
    if lift:  # the plate rose off its table
        lines.append('lift = { min = 1, unit = "1" }')
    if spec.schedule == "boost_hold":  # the hold current must keep the tip on the target
        lines.append('final_gap = { max = 0, unit = "m" }')
    return "\n".join(lines) + "\n"


def stop_time(spec: Spec) -> float:
    """Stop time [s] of the verification runs: ``verify.stop_time``, or the scene's."""
    return float(spec.verify["stop_time"] or spec.scene.scene["stop_time"])


def cosimulate(
    spec: Spec,
    c: opt.Candidate | None,
    points: Points,
    out_dir: Path,
    label: str,
    workers: int | None,
    scheduler: Any = None,
) -> xr.Dataset:
    """Write the design's scene and study into ``out_dir`` and run the study; its dataset."""
    stop = stop_time(spec)
    scene_file = out_dir / f"{label}_scene.toml"
    header = f"Written by cosim design from {spec.source}" + (
        f": {describe(c)}" if c else ": the scene's own design"
    )
    scene_text = to_toml(scene_dict(spec, c, f"{spec.name}_{label}"), header)
    study_file = out_dir / f"{label}_study.toml"
    text = study_text(spec, scene_file.name, points, label, stop)
    out = out_dir / f"{label}_study.h5"
    same = all(f.exists() and f.read_text() == t for f, t in ((scene_file, scene_text), (study_file, text)))
    if not same:  # another design or other points: start afresh (the same ones resume, cosim.study)
        out.unlink(missing_ok=True)
        shutil.rmtree(out.with_name(out.name + ".cases"), ignore_errors=True)
        scene_file.write_text(scene_text)
        study_file.write_text(text)
    if c is not None and c.hold_current is not None:
        driver.build(out_dir)
    return runner.study(study_file, out=out, workers=workers, scheduler=scheduler, progress=False)
