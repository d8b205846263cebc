"""Replaying an optimal current schedule in the co-simulation (docs/scheduling.md).

:class:`ScheduleUnit` is a native co-simulation unit with one output,
``voltage`` [V], that follows a piecewise-constant schedule: ``V(t) = V_j``
for ``t_j <= t < t_{j+1}`` (right-continuous; before ``t_0`` the first value,
from the last node on the last value).  :func:`attach_schedule` adds it to an
:class:`~cosim.assembly.builder.Assembly` and replaces the coil's fixed ``voltage``
input by a connection from it.

Exactness: with the zero-order hold (``extrapolation = 0``) of the explicit
``jacobi`` and ``gauss-seidel`` masters a stateful unit receives, over the macro
step ``[t_k, t_k + h]``, the outputs at ``t_k`` of the units after it in the
Gauss-Seidel order.  The schedule unit is therefore put last in that order, so the
coil integrates ``[t_k, t_k + h]`` with ``V(t_k)`` -- exactly the schedule when
every grid node is a communication point (checked); a replay therefore holds unless
the scene sets ``extrapolation`` (the master's default, 2, is not used).  With ``extrapolation = k >= 1``
(second- and third-order coupling of the finger and the magnetic force, which a
landing on a magnet needs: docs/scheduling.md) the master's input polynomial for
the coil is built from the last ``k`` communication points and so rounds every
voltage jump off over ``k`` macro steps; the verification reports the resulting
current discrepancy.  Iterated couplings evaluate the schedule at ``t_k + h`` (a
shift of one step) and adaptive steps need not hit the nodes: both are refused.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import xarray as xr

from cosim.core.events import Crossing, crossing
from cosim.errors import CosimError
from cosim.master import Connection
from cosim.units import Unit, UnitStats, ports_from

REPLAY_ALGORITHMS = ("jacobi", "gauss-seidel", "auto")
"""``auto`` is accepted: a schedule unit needs co-simulation, so ``auto`` runs Gauss-Seidel."""


class ScheduleUnit(Unit):
    """Piecewise-constant output ``port`` [``unit``] on the grid ``times`` (``len(values) + 1`` nodes)."""

    stateful = True
    feedthrough = False

    def __init__(
        self, name: str, times: np.ndarray, values: np.ndarray, port: str = "voltage", unit: str = "V"
    ) -> None:
        super().__init__(name)
        self.times = np.asarray(times, dtype=float)
        self.values = np.asarray(values, dtype=float)
        if self.times.ndim != 1 or self.values.shape != (len(self.times) - 1,) or len(self.values) < 1:
            raise CosimError(
                f"schedule: expected N + 1 node times and N values, got {self.times.shape} and {self.values.shape}"
            )
        if not np.all(np.diff(self.times) > 0) or not np.all(np.isfinite(self.values)):
            raise CosimError("schedule: node times must increase and values must be finite")
        self.outputs_ = ports_from([(port, 1, unit)])
        self.t = float(self.times[0])
        # nodes closer than this to t count as reached (t is t0 + k h, nodes j T / N)
        self._eps = 1e-9 * max(1.0, float(np.max(np.abs(self.times))))

    def value(self, t: float) -> float:
        """The scheduled value at time ``t`` [s] (right-continuous)."""
        j = int(np.searchsorted(self.times, t + self._eps, side="right")) - 1
        return float(self.values[min(max(j, 0), len(self.values) - 1)])

    def initialize(self, t0: float) -> None:
        self.stats = UnitStats()
        self.t = float(t0)

    def set_inputs(self, u: np.ndarray) -> None:
        pass

    def step(self, t: float, h: float) -> None:
        self.t = t + h
        self.stats.steps += 1

    def outputs(self) -> np.ndarray:
        return np.array([self.value(self.t)])

    def save_state(self) -> Any:
        return self.t

    def restore_state(self, state: Any) -> None:
        self.t = float(state)


def _grid(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    if "node_time" not in ds or "interval_voltage" not in ds:
        raise CosimError(
            "not a schedule dataset: expected node_time and interval_voltage (run cosim schedule)"
        )
    return np.asarray(ds["node_time"].values, dtype=float), np.asarray(
        ds["interval_voltage"].values, dtype=float
    )


def attach_schedule(assembly: Any, schedule_dataset: xr.Dataset, coil_part: str) -> ScheduleUnit:
    """Drive ``coil_part``'s voltage from the schedule in ``schedule_dataset``.

    Adds a :class:`ScheduleUnit` (named ``schedule``, or ``schedule_<coil>`` if
    taken), removes ``assembly.fixed_inputs[(coil_part, "voltage")]``, connects
    the unit's ``voltage`` to the coil and puts the unit last in the
    Gauss-Seidel order.  Refuses settings under which the replay would not be
    the schedule (see the module docstring).
    """
    key = (coil_part, "voltage")
    if assembly.scene.parts.get(coil_part, {}).get("drive") == "current":
        raise CosimError(
            f'schedule: parts.{coil_part}.drive is "current": a schedule replaces the voltage of a '
            'voltage-driven coil (use drive = "voltage")'
        )
    if key not in assembly.fixed_inputs:
        raise CosimError(
            f"schedule: '{coil_part}' has no fixed voltage input to replace (is it a coil part?)"
        )
    s = assembly.settings
    if s.algorithm not in REPLAY_ALGORITHMS or s.adaptive:
        raise CosimError(
            "schedule replay needs a fixed-step master with algorithm jacobi, gauss-seidel or auto "
            f"(got {s.algorithm}, adaptive {s.adaptive})"
        )
    part = assembly.scene.parts.get(coil_part, {})
    if part.get("limit_policy") == "cut":
        raise CosimError(
            f"schedule: parts.{coil_part}.limit_policy 'cut' switches off the fixed voltage input, "
            "which the schedule replaces; use 'flag' or 'stop'"
        )
    if s.extrapolation is None:  # the master's default (2) would round the voltage steps off: hold
        s.extrapolation = 0
    times, values = _grid(schedule_dataset)
    h = float(s.step)
    k = (times - s.start_time) / h
    bad = np.abs(k - np.round(k)) > 1e-6
    if bad.any():
        raise CosimError(
            f"schedule node t = {times[int(np.argmax(bad))]:.9g} s is not a communication point of the "
            f"macro step {h:g} s (choose a step that divides the schedule's grid)"
        )
    names = {u.name for u in assembly.units}
    name = "schedule" if "schedule" not in names else f"schedule_{coil_part}"
    unit = ScheduleUnit(name, times, values)
    del assembly.fixed_inputs[key]
    assembly.units.append(unit)
    assembly.connections.append(Connection(name, "voltage", coil_part, "voltage"))
    s.order = tuple(o for o in s.order if o != name)  # units not in the order go last
    return unit


# ---------------------------------------------------------------------------------------------- verification


def _vector(
    run: xr.Dataset, connections: list[Any], poses: dict[str, Any], mag: str, elem: str, port: str
) -> Any:
    """``elem``'s position/velocity as the magnetic unit saw it: the connected output, or the fixed pose."""
    for c in connections:
        su, sp, du, dp = (c.src_unit, c.src_port, c.dst_unit, c.dst_port) if hasattr(c, "src_unit") else c
        if du == mag and dp == f"{elem}_{port}":
            return np.asarray(run[f"{su}__{sp}"].values, dtype=float)
    if port == "velocity":
        return np.zeros((run.sizes["time"], 3))
    return np.tile(np.asarray(poses[elem][port], dtype=float), (run.sizes["time"], 1))


def _check(
    checks: dict[str, dict[str, Any]],
    name: str,
    value: float,
    limit: float,
    unit_: str,
    what: str,
    upper: bool = True,
) -> None:
    """Record constraint ``name`` in ``checks``: ``value <= limit`` (``upper``) or ``value >= limit``."""
    ok = bool(value <= limit) if upper else bool(value >= limit)
    checks[name] = {
        "ok": ok,
        "value": float(value),
        "limit": float(limit),
        "unit": unit_,
        "what": what,
        "kind": "max" if upper else "min",
    }


def _coil_checks(
    schedule_ds: xr.Dataset,
    run: xr.Dataset,
    s: dict[str, Any],
    unit: str,
    within: np.ndarray,
    checks: dict[str, dict[str, Any]],
) -> dict[str, float]:
    """The coil's discrepancies (current [A], temperature [K]: largest |co-simulation -
    prediction| up to the horizon) and its checks: voltage, current and temperature limits."""
    coil = schedule_ds.attrs["coil"]
    t = np.asarray(run["time"].values, dtype=float)
    tp = np.asarray(schedule_ds["time"].values, dtype=float)
    T = np.asarray(run[f"{coil}__temperature"].values, dtype=float)
    i = np.asarray(run[f"{coil}__current"].values, dtype=float)
    V = np.asarray(run[f"{unit}__voltage"].values, dtype=float)
    disc: dict[str, float] = {}
    disc["current"] = float(
        np.max(np.abs(i[within] - np.interp(t[within], tp, schedule_ds["coil_current"].values)))
    )
    disc["temperature"] = float(
        np.max(np.abs(T[within] - np.interp(t[within], tp, schedule_ds["coil_temperature"].values)))
    )
    _check(checks, "voltage_max", float(np.max(np.abs(V))), s["voltage_max"], "V", "|V| <= voltage_max")
    _check(checks, "current_max", float(np.max(np.abs(i))), s["current_max"], "A", "|i| <= current_max")
    bound = float(s["temperature_max"] - s["temperature_margin"])
    _check(
        checks, "temperature_max", float(np.max(T)), bound, "K", "T <= temperature_max - temperature_margin"
    )
    return disc


def _magnetic_block(run: xr.Dataset, coil: str, target: str) -> str | None:
    """The magnetic unit of the run that reports the gap between ``coil`` and ``target`` (None: none)."""
    mags = [
        str(v)[: -len(f"__gap_{a}_{b}")]
        for v in run.data_vars
        for a, b in ((coil, target), (target, coil))
        if str(v).endswith(f"__gap_{a}_{b}")
    ]
    return mags[0] if mags else None


def _gap_and_force(
    schedule_ds: xr.Dataset, run: xr.Dataset, connections: list[Any], poses: dict[str, Any], mag: str | None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(gap [m], attraction [N]) between the coil and the target over the run.

    With a magnetic block ``mag``: its gap, and its magnetic force on the coil along the line
    from the coil to the target; without one, if the run reports the coil's moment: no gap and
    the coaxial dipole attraction at the schedule's hold distance; otherwise neither."""
    coil, target = schedule_ds.attrs["coil"], schedule_ds.attrs["target"]
    if mag is not None:
        gvar = next(
            v
            for v in run.data_vars
            if str(v).startswith(f"{mag}__gap_") and coil in str(v) and target in str(v)
        )
        gap = np.asarray(run[gvar].values, dtype=float)
        pa = _vector(run, connections, poses, mag, coil, "position")
        pb = _vector(run, connections, poses, mag, target, "position")
        r = pb - pa
        rhat = r / np.linalg.norm(r, axis=1, keepdims=True)
        force = np.sum(np.asarray(run[f"{mag}__{coil}_magnetic_force"].values) * rhat, axis=1)
        return gap, force
    if f"{coil}__moment" in run:
        from cosim.schedule.optimise import _coaxial_force

        m = np.asarray(run[f"{coil}__moment"].values, dtype=float)
        force = _coaxial_force(
            m, float(schedule_ds.attrs["target_moment"]), float(schedule_ds.attrs["hold_distance"])
        )
        return None, force
    return None, None


def _approach_speed(
    run: xr.Dataset,
    connections: list[Any],
    poses: dict[str, Any],
    mag: str,
    coil: str,
    target: str,
    t: np.ndarray,
    hit: Crossing,
) -> float:
    """The closing speed [m/s] of ``coil`` and ``target`` at the contact ``hit`` (index ``k >= 2``):
    the speed at the last two samples before contact, extrapolated linearly to the contact time."""
    pa = _vector(run, connections, poses, mag, coil, "position")
    pb = _vector(run, connections, poses, mag, target, "position")
    va = _vector(run, connections, poses, mag, coil, "velocity")
    vb = _vector(run, connections, poses, mag, target, "velocity")
    r = pb - pa
    speed = -np.sum(r * (vb - va), axis=1) / np.linalg.norm(r, axis=1)
    k = hit.index
    slope = (speed[k - 1] - speed[k - 2]) / (t[k - 1] - t[k - 2])
    return float(speed[k - 1] + slope * (hit.time - t[k - 1]))


def _landing_checks(
    schedule_ds: xr.Dataset,
    run: xr.Dataset,
    connections: list[Any],
    poses: dict[str, Any],
    mag: str,
    gap: np.ndarray,
    force: np.ndarray,
    checks: dict[str, dict[str, Any]],
) -> dict[str, float]:
    """A soft landing's checks: the first contact (where the gap reaches 0,
    :func:`cosim.core.events.crossing`) by the horizon and, when at least two samples precede
    it, the approach speed there, the attraction while in contact and the gap at the end.
    Returns the discrepancies of the gap (up to the horizon) and the bounce after contact [m]."""
    s = json.loads(schedule_ds.attrs["settings"])
    coil, target = schedule_ds.attrs["coil"], schedule_ds.attrs["target"]
    t = np.asarray(run["time"].values, dtype=float)
    tp = np.asarray(schedule_ds["time"].values, dtype=float)
    horizon = float(s["horizon"])
    within = t <= horizon * (1 + 1e-12)
    need = float(s["holding_force"])
    disc = {"gap": float(np.max(np.abs(gap[within] - np.interp(t[within], tp, schedule_ds["gap"].values))))}
    hit = crossing(t, gap)
    t_c = hit.time
    _check(
        checks,
        "arrival",
        t_c if math.isfinite(t_c) else math.inf,
        horizon + float(s["time_tolerance"]),
        "s",
        "first contact by horizon + time_tolerance",
    )
    if hit.index < 2:
        return disc
    v_c = _approach_speed(run, connections, poses, mag, coil, target, t, hit)
    _check(checks, "approach_speed_max", v_c, s["approach_speed_max"], "m/s", "approach speed at contact")
    touching = (t >= t_c) & (gap <= 0.0)
    if need > 0 and touching.any():
        _check(
            checks,
            "holding_force",
            float(np.min(force[touching])),
            need,
            "N",
            "attraction while in contact",
            upper=False,
        )
    _check(checks, "held_at_end", float(gap[-1]), float(s["gap_tolerance"]), "m", "gap at the end of the run")
    disc["bounce"] = float(max(np.max(gap[t >= t_c]), 0.0))
    return disc


def _prediction_checks(
    disc: dict[str, float], tol: dict[str, float], checks: dict[str, dict[str, Any]]
) -> None:
    """The discrepancies that have a tolerance (temperature, gap) as constraints; others are reported only."""
    for key, value in disc.items():
        if key not in tol:  # reported, not a constraint
            continue
        _check(
            checks,
            f"prediction_{key}",
            value,
            tol[key],
            "m" if key == "gap" else "K",
            f"largest |co-simulation - prediction| of the {key} over the horizon",
        )


def verify(
    schedule_ds: xr.Dataset, run: xr.Dataset, connections: list[Any], unit: str = "schedule"
) -> dict[str, Any]:
    """Compare a replay ``run`` with the schedule's prediction and check every constraint in it.

    Returns ``{"discrepancy": {...}, "constraints": {name: {ok, value, limit, unit, what}},
    "ok": bool}``; the discrepancies are the largest |co-simulation - prediction| over the
    schedule's horizon (the prediction interpolated linearly to the co-simulation's samples)."""
    s = json.loads(schedule_ds.attrs["settings"])
    coil, target = schedule_ds.attrs["coil"], schedule_ds.attrs["target"]
    t = np.asarray(run["time"].values, dtype=float)
    within = t <= float(s["horizon"]) * (1 + 1e-12)
    checks: dict[str, dict[str, Any]] = {}
    tol: dict[str, float] = {
        "temperature": float(s["temperature_tolerance"]),
        "gap": float(s["gap_tolerance"]),
    }
    disc = _coil_checks(schedule_ds, run, s, unit, within, checks)
    mag = _magnetic_block(run, coil, target)
    poses = json.loads(run.attrs.get("initial_poses", "{}") or "{}")
    gap, force = _gap_and_force(schedule_ds, run, connections, poses, mag)
    need = float(s["holding_force"])
    if schedule_ds.attrs["problem"] == "soft_landing":
        if mag is None or gap is None or force is None:
            raise CosimError(
                f"schedule replay: no magnetic block couples '{coil}' and '{target}' in this scene, "
                "so the landing cannot be checked"
            )
        disc.update(_landing_checks(schedule_ds, run, connections, poses, mag, gap, force, checks))
    elif need > 0 and force is not None:
        on = t >= float(s["ramp"]) - 1e-12
        _check(
            checks,
            "holding_force",
            float(np.min(force[on])),
            need,
            "N",
            "attraction from the ramp's end on",
            upper=False,
        )
    _prediction_checks(disc, tol, checks)
    return {
        "discrepancy": disc,
        "tolerance": tol,
        "constraints": checks,
        "ok": all(c["ok"] for c in checks.values()),
    }


def load(schedule: Any) -> xr.Dataset:
    """A schedule dataset, or the file it was written to."""
    if isinstance(schedule, xr.Dataset):
        ds = schedule
    else:
        from pathlib import Path

        from cosim.assembly import results

        path = Path(schedule)
        if not path.exists():
            raise CosimError(f"{path}: schedule file not found")
        try:
            ds = results.read(path)
        except (OSError, ValueError) as exc:
            raise CosimError(f"{path}: not a readable schedule dataset ({exc})") from None
    times, volts = _grid(ds)
    for key in ("coil", "settings", "problem"):
        if key not in ds.attrs:
            raise CosimError(f"not a schedule dataset: attribute '{key}' missing (run cosim schedule)")
    _check_values(times, volts)
    return ds


def _check_values(times: np.ndarray, volts: np.ndarray) -> None:
    """Finite, increasing node times and finite voltages within the magnitude limit of a voltage."""
    from cosim.core import limits, quantities

    if len(times) != len(volts) + 1 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
        raise CosimError("schedule: node_time must be finite and increasing, one more node than intervals")
    if not np.all(np.isfinite(volts)):
        raise CosimError("schedule: interval_voltage must be finite")
    worst = float(np.max(np.abs(volts))) if len(volts) else 0.0
    try:
        limits.check_magnitude("schedule", "interval_voltage", worst, quantities.parse("V").dims, "V")
    except CosimError as exc:
        raise CosimError(str(exc)) from None


def check_scene(schedule_ds: xr.Dataset, name: str, text: str) -> None:
    """A schedule replays only on the scene it was made for: the same scene name and file text
    (``--set`` overrides may differ: a replay under changed parameters is a robustness check)."""
    made_for = str(schedule_ds.attrs.get("scene_name", ""))
    if not made_for:
        raise CosimError("the schedule records no scene (made by an older cosim): run cosim schedule again")
    if made_for != name:
        raise CosimError(
            f"the schedule was made for scene '{made_for}', not '{name}': replay it on "
            f"'cosim run {made_for} --schedule ...' or make one for '{name}'"
        )
    recorded = str(schedule_ds.attrs.get("scene_text", ""))
    if recorded and text and recorded != text:
        raise CosimError(
            f"the scene file of '{name}' has changed since the schedule was made: run cosim schedule again"
        )


def describe(run: xr.Dataset, schedule_ds: xr.Dataset, assembly: Any, unit: str) -> xr.Dataset:
    """Attach the replay's verification to the run dataset (``schedule_verification``, JSON)."""
    report = verify(schedule_ds, run, assembly.connections, unit)
    run.attrs["schedule_verification"] = json.dumps(report, sort_keys=True)
    run.attrs["schedule_scene"] = str(schedule_ds.attrs.get("scene_name", ""))
    run.attrs["schedule_problem"] = str(schedule_ds.attrs["problem"])
    run.attrs["schedule_ok"] = int(report["ok"])
    return run


def report_lines(run: xr.Dataset) -> list[str]:
    """What ``cosim run --schedule`` prints: discrepancies and constraint checks."""
    rep = json.loads(run.attrs["schedule_verification"])
    scale = {"m": (1e3, "mm"), "m/s": (1e3, "mm/s"), "s": (1e3, "ms")}
    lines = [f"  schedule replay     {'every constraint holds' if rep['ok'] else 'CONSTRAINT VIOLATED'}"]
    d = rep["discrepancy"]
    parts = [f"temperature {d['temperature']:.3g} K", f"current {d['current'] * 1e3:.3g} mA"]
    if "gap" in d:
        parts.insert(0, f"gap {d['gap'] * 1e3:.3g} mm")
    lines.append(f"  largest discrepancy {', '.join(parts)} (co-simulation - prediction, up to the horizon)")
    if "bounce" in d:
        lines.append(f"  bounce after contact {d['bounce'] * 1e3:.3g} mm")
    for name, c in rep["constraints"].items():
        f, u = scale.get(c["unit"], (1.0, c["unit"]))
        rel = "<=" if c["kind"] == "max" else ">="
        lines.append(
            f"    {'ok ' if c['ok'] else 'NO '} {name:<22s} {c['value'] * f:.4g} {rel} {c['limit'] * f:.4g} {u}  ({c['what']})"
        )
    return lines
