"""The schedule dataset and its plot (docs/scheduling.md).

Dataset of ``cosim schedule`` (all variables with ``units`` and ``long_name``):

* dimension ``time``: the prediction (the monolithic model integrated by CVODES under the
  optimal voltage), ``coil_voltage`` [V], ``coil_current`` [A], ``coil_temperature`` [K],
  ``power`` [W], ``energy`` [J] (cumulative), ``holding_force`` [N]; soft landing also
  ``gap`` [m] and ``approach_speed`` [m/s];
* dimensions ``node`` / ``interval``: the decision grid ``node_time`` [s] and the
  piecewise-constant ``interval_voltage`` [V] (what the replay applies);
* dimension ``baseline``: constant-current baselines (ideal current driver) on the same time
  axis, ``baseline_coil_current`` etc., and their scalars;
* scalars: ``optimal_energy`` [J], ``peak_coil_temperature`` [K], ``min_holding_force`` [N],
  soft landing ``arrival_gap`` [m] and ``arrival_approach_speed`` [m/s] (at the arrival time),
  ``landing_time`` [s] and ``landing_speed`` [m/s] (at the first contact), the collocation
  errors against the prediction;
* attrs: problem, coil, target, settings (JSON, SI), solver, ``solver_status``,
  ``iterations``, ``solve_time``, refinements and back-off, scene text and provenance.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402

from cosim.assembly import builder  # noqa: E402
from cosim.core.events import crossing, first_crossing  # noqa: E402
from cosim.schedule.optimise import Outcome, Trajectory  # noqa: E402

LONG = {
    "coil_voltage": ("V", "coil drive voltage (piecewise constant schedule)"),
    "coil_current": ("A", "coil current"),
    "coil_temperature": ("K", "coil winding temperature"),
    "power": ("W", "Joule power R(T) i^2"),
    "energy": ("J", "Joule energy since t = 0"),
    "holding_force": ("N", "magnetic attraction between coil and target along their line of centres"),
    "gap": ("m", "centre distance minus contact distance of coil and target"),
    "approach_speed": ("m/s", "closing speed of coil and target (-d gap/dt)"),
}


BASELINE_SERIES = {"energy": "baseline_cumulative_energy", "approach_speed": "baseline_closing_speed"}
"""Names of the baselines' time series where ``baseline_<name>`` is taken by a per-baseline total."""


def _series(ocp: Any, traj: Trajectory) -> dict[str, np.ndarray]:
    z = traj.z
    out = {
        "coil_voltage": traj.voltage,
        "coil_current": z[ocp.z("current")],
        "coil_temperature": z[ocp.z("temperature")],
        "power": z[ocp.z("power")],
        "energy": traj.energy,
        "holding_force": z[ocp.z("holding_force")],
    }
    if ocp.problem == "soft_landing":
        out["gap"] = z[ocp.z("gap")]
        out["approach_speed"] = -z[ocp.z("gap_rate")]
    return out


def _collocation_errors(out: Outcome) -> dict[str, float]:
    """Largest difference at the grid nodes between the NLP's states and the prediction."""
    ocp, sol, pred = out.ocp, out.solution, out.prediction
    nodes = sol.nodes
    z = ocp.f_nlp.map(nodes.shape[1])(nodes, 0.0, ca.repmat(ca.DM(ocp.model.P0), 1, nodes.shape[1]))[1]
    z = z.full()
    idx = np.arange(nodes.shape[1]) * out.samples
    errs = {"temperature": float(np.max(np.abs(z[ocp.z("temperature")] - pred.z[ocp.z("temperature"), idx])))}
    if ocp.problem == "soft_landing":
        errs["gap"] = float(np.max(np.abs(z[ocp.z("gap")] - pred.z[ocp.z("gap"), idx])))
    return errs


def _limit_time(ocp: Any, traj: Trajectory, bound: float) -> float:
    """First time [s] the winding temperature of ``traj`` reaches ``bound`` [K] (NaN: never),
    by the event rule of :mod:`cosim.core.events`."""
    return first_crossing(traj.time, traj.z[ocp.z("temperature")], bound, "up")


def _landing(ocp: Any, traj: Trajectory) -> tuple[float, float]:
    """(time [s], approach speed [m/s]) of the first contact of ``traj``: where its gap reaches 0
    (:func:`cosim.core.events.crossing`), with ``-d gap/dt`` interpolated there; the end of the
    trajectory if it touches nowhere before (e.g. the same-arrival baseline touches exactly at
    the end).  A soft landing never starts in contact (refused by the feasibility check)."""
    c = crossing(traj.time, traj.z[ocp.z("gap")])
    rate = traj.z[ocp.z("gap_rate")]
    if not c.found:
        return float(traj.time[-1]), float(-rate[-1])
    return c.time, -c.interpolate(rate)


def _prediction_series(ocp: Any, pred: Trajectory) -> dict[str, Any]:
    """The time series of the prediction (the optimal schedule simulated), as dataset variables."""
    data: dict[str, Any] = {}
    for name, values in _series(ocp, pred).items():
        unit, long_name = LONG[name]
        data[name] = ("time", values, {"units": unit, "long_name": f"{long_name} (prediction)"})
    return data


def _baseline_series(ocp: Any, baselines: dict[str, tuple[float, Trajectory]]) -> dict[str, Any]:
    """The time series of the constant-current baselines on the ``(baseline, time)`` dimensions."""
    names = list(baselines)
    per = {name: _series(ocp, tr) for name, (_, tr) in baselines.items()}
    data: dict[str, Any] = {}
    for key in per[names[0]]:
        unit, long_name = LONG[key]
        if key == "coil_voltage":
            long_name = "coil voltage R(T) i_b of the ideal current driver"
        data[BASELINE_SERIES.get(key, f"baseline_{key}")] = (
            ("baseline", "time"),
            np.array([per[n][key] for n in names]),
            {"units": unit, "long_name": f"{long_name}, constant-current baseline"},
        )
    return data


BASELINE_SCALARS = {
    "current": ("baseline_current", "A", "current held by the ideal current driver"),
    "energy": ("baseline_energy", "J", "Joule energy of the baseline over the horizon"),
    "peak": ("baseline_peak_temperature", "K", "highest winding temperature of the baseline"),
    "limit": (
        "baseline_limit_time",
        "s",
        "first time the baseline reaches temperature_max - margin (NaN: never)",
    ),
    "class": (
        "baseline_class_limit_time",
        "s",
        "first time the baseline reaches temperature_max (NaN: never)",
    ),
    "contact": ("baseline_contact_time", "s", "first contact of the baseline"),
    "speed": ("baseline_approach_speed", "m/s", "approach speed of the baseline at its first contact"),
}
"""Per-baseline scalars: key -> (variable, unit, long_name); contact and speed: soft landing only."""


def _baseline_scalars(ocp: Any, baselines: dict[str, tuple[float, Trajectory]]) -> dict[str, Any]:
    """The per-baseline scalars of :data:`BASELINE_SCALARS` on the ``baseline`` dimension."""
    s = ocp.settings
    scal: dict[str, list[float]] = {k: [] for k in BASELINE_SCALARS}
    for _, (i_b, tr) in baselines.items():
        scal["current"].append(i_b)
        scal["energy"].append(float(tr.energy[-1]))
        scal["peak"].append(float(np.max(tr.z[ocp.z("temperature")])))
        scal["limit"].append(_limit_time(ocp, tr, ocp.temperature_bound))
        scal["class"].append(_limit_time(ocp, tr, float(s["temperature_max"])))
        if ocp.problem == "soft_landing":
            t_c, v_c = _landing(ocp, tr)
            scal["contact"].append(t_c)
            scal["speed"].append(v_c)
    return {
        name: ("baseline", np.array(scal[key]), {"units": unit, "long_name": long_name})
        for key, (name, unit, long_name) in BASELINE_SCALARS.items()
        if scal[key]
    }


def _scalars(out: Outcome) -> dict[str, tuple[float, str, str]]:
    """The scalars of the schedule: name -> (value, unit, long_name); energy, peak temperature,
    the temperature bound, the weakest required holding force, for a soft landing the arrival
    and the first contact, and the collocation errors (all of the prediction)."""
    ocp, pred = out.ocp, out.prediction
    s = ocp.settings
    T = pred.z[ocp.z("temperature")]
    scalars = {
        "optimal_energy": (
            float(pred.energy[-1]),
            "J",
            "Joule energy of the schedule over the horizon (prediction)",
        ),
        "peak_coil_temperature": (float(np.max(T)), "K", "highest winding temperature (prediction)"),
        "temperature_bound": (ocp.temperature_bound, "K", "temperature_max - temperature_margin"),
    }
    on = pred.time >= float(s["ramp"]) - 1e-12 if ocp.problem == "long_hold" else pred.time >= pred.time[-1]
    scalars["min_holding_force"] = (
        float(np.min(pred.z[ocp.z("holding_force"), on])),
        "N",
        "smallest holding force where it is required (prediction)",
    )
    if ocp.problem == "soft_landing":
        scalars.update(_landing_scalars(ocp, pred))
    for key, err in _collocation_errors(out).items():
        unit = "m" if key == "gap" else "K"
        scalars[f"collocation_{key}_error"] = (
            err,
            unit,
            f"largest |NLP - prediction| of the {key} at the nodes",
        )
    return scalars


def _landing_scalars(ocp: Any, pred: Trajectory) -> dict[str, tuple[float, str, str]]:
    """The arrival (gap, approach speed at the arrival time) and the first contact (time,
    speed; the arrival if no contact before the end) of a soft landing's prediction."""
    t_land, v_land = _landing(ocp, pred)
    return {
        "arrival_gap": (
            float(pred.z[ocp.z("gap"), -1]),
            "m",
            "gap at the arrival time (prediction)",
        ),
        "arrival_approach_speed": (
            float(-pred.z[ocp.z("gap_rate"), -1]),
            "m/s",
            "approach speed at the arrival time (prediction)",
        ),
        "landing_time": (
            t_land,
            "s",
            "first contact of the prediction (the arrival time if none before)",
        ),
        "landing_speed": (v_land, "m/s", "approach speed at the first contact (prediction)"),
    }


def to_dataset(out: Outcome) -> xr.Dataset:
    """The schedule dataset of a solved :class:`~cosim.schedule.Outcome`."""
    ocp, sol, pred = out.ocp, out.solution, out.prediction
    s = ocp.settings
    data: dict[str, Any] = _prediction_series(ocp, pred)
    data.update(_baseline_series(ocp, out.baselines))
    data.update(_baseline_scalars(ocp, out.baselines))
    data["interval_voltage"] = (
        "interval",
        sol.voltages,
        {"units": "V", "long_name": "scheduled voltage per interval"},
    )
    for name, (value, unit, long_name) in _scalars(out).items():
        data[name] = ((), value, {"units": unit, "long_name": long_name})
    ds = xr.Dataset(
        data,
        coords={
            "time": ("time", pred.time, {"units": "s", "long_name": "time"}),
            "node_time": ("node", ocp.grid, {"units": "s", "long_name": "decision grid nodes"}),
            "baseline": (
                "baseline",
                np.array(list(out.baselines)),
                {"long_name": "constant-current baseline"},
            ),
        },
    )
    sc = ocp.scene
    d = int(s["collocation_degree"])
    ds.attrs.update(
        {
            "problem": ocp.problem,
            "coil": str(s["coil"]),
            "target": str(s["target"]),
            "scene_name": sc.name,
            "scene_source": sc.source,
            "scene_text": sc.text,
            "settings": json.dumps({k: v for k, v in s.items()}, sort_keys=True),
            "solver": f"IPOPT via CasADi Opti; direct collocation, Radau degree {d}, one element per "
            "interval; "
            + (
                "exact Hessian (forward over reverse derivatives of the compiled model)"
                if ocp.info.get("exact_hessian")
                else "limited-memory Hessian; finite-difference derivatives of the compiled model"
            ),
            "solver_status": sol.status,
            "solver_certified": int(sol.certified),
            "iterations": sol.iterations,
            "iterations_total": int(sum(it for _, it, _ in ocp.info.get("solves", []))),
            "solves": json.dumps(ocp.info.get("solves", [])),
            "compile_time": float(ocp.info.get("compile_time", 0.0)),
            "baseline_time": float(ocp.info.get("baseline_time", 0.0)),
            "solve_time": sol.solve_time,
            "wall_time": out.wall_time,
            "nlp_variables": sol.sizes["variables"],
            "nlp_constraints": sol.sizes["constraints"],
            "refinements": out.refinements,
            "backoff": json.dumps(out.backoff, sort_keys=True),
            "feasibility": json.dumps({k: float(v) for k, v in out.feasibility.items()}, sort_keys=True),
            "prediction": "the assembly's monolithic model (contact law included) integrated by CVODES "
            "(reltol 1e-8, abstol 1e-10) under the piecewise-constant schedule",
            "baseline_driver": "ideal current driver: V(t) = R(T(t)) i_b with the current starting at i_b "
            "(L di/dt = 0); 'paper': baseline_current; 'same_arrival': the constant current reaching "
            "contact at the arrival time",
            "after_horizon": "the replay holds the last interval's voltage after the last node",
            "hold_distance": ocp.hold_distance,
            "target_moment": ocp.target_moment,
            "versions": json.dumps(builder.versions(), sort_keys=True),
        }
    )
    return ds


def plot(ds: xr.Dataset, path: str | Path) -> Path:
    """Schedule beside the constant-current baselines: voltage, current, temperature, gap/force."""
    path = Path(path)
    t = ds["time"].values
    long_hold = ds.attrs["problem"] == "long_hold"
    scale, tunit = (1 / 60.0, "min") if long_hold else (1e3, "ms")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    panels = [
        ("coil_voltage", "voltage [V]", 1.0, 0.0),
        ("coil_current", "current [A]", 1.0, 0.0),
        ("coil_temperature", "winding temperature [°C]", 1.0, -273.15),
        ("holding_force", "holding force [N]", 1.0, 0.0) if long_hold else ("gap", "gap [mm]", 1e3, 0.0),
    ]
    for ax, (name, label, f, off) in zip(axes.flat, panels, strict=True):
        ax.plot(t * scale, ds[name].values * f + off, color="C0", lw=1.8, label="optimal schedule")
        for k, b in enumerate(ds["baseline"].values):
            i_b = float(ds["baseline_current"].values[k])
            ax.plot(
                t * scale,
                ds[f"baseline_{name}"].values[k] * f + off,
                color=f"C{k + 1}",
                lw=1.0,
                ls="--",
                label=f"constant {i_b:.3g} A ({b})",
            )
        ax.set(ylabel=label)
        ax.grid(alpha=0.3)
    settings = json.loads(ds.attrs["settings"])
    ax = axes[1, 0]
    ax.axhline(settings["temperature_max"] - 273.15, color="k", lw=0.8, label="temperature_max")
    ax.axhline(float(ds["temperature_bound"]) - 273.15, color="k", lw=0.8, ls=":", label="max - margin")
    if long_hold:
        axes[1, 1].axhline(settings["holding_force"], color="k", lw=0.8, ls=":", label="required")
    else:
        axes[1, 1].axhline(0.0, color="k", lw=0.5)
    for ax in axes.flat:
        ax.legend(fontsize=7)
    for ax in axes[1]:
        ax.set_xlabel(f"time [{tunit}]")
    e, eb = float(ds["optimal_energy"]), ds["baseline_energy"].values
    fig.suptitle(
        f"{ds.attrs['scene_name']}: {ds.attrs['problem']}, energy {e:.4g} J vs baselines "
        + ", ".join(f"{x:.4g} J" for x in eb)
        + f"  (IPOPT {ds.attrs['solver_status']}, {ds.attrs['iterations']} it.)"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def summary_lines(ds: xr.Dataset) -> list[str]:
    """What ``cosim schedule`` prints."""
    s = json.loads(ds.attrs["settings"])
    lines = [
        f"schedule {ds.attrs['scene_name']} ({ds.attrs['problem']}): IPOPT {ds.attrs['solver_status']}"
        + ("" if ds.attrs["solver_certified"] else " (last iterate feasible, optimality not certified)")
        + f", {ds.attrs['iterations']} iterations ({ds.attrs['iterations_total']} in "
        f"{1 + ds.attrs['refinements']} solves), {ds.attrs['solve_time']:.3g} s; "
        f"{ds.attrs['nlp_variables']} variables, wall time {ds.attrs['wall_time']:.3g} s",
        f"  grid                {ds.sizes['interval']} intervals to {s['horizon']:g} s",
        f"  optimal energy      {float(ds['optimal_energy']):.4g} J",
    ]
    for k, b in enumerate(ds["baseline"].values):
        row = f"  baseline {b:<13s}{float(ds['baseline_current'][k]):.4g} A: {float(ds['baseline_energy'][k]):.4g} J"
        lim = float(ds["baseline_class_limit_time"][k])
        row += (
            f", reaches temperature_max at {lim:.4g} s"
            if math.isfinite(lim)
            else ", stays below temperature_max"
        )
        if "baseline_approach_speed" in ds:
            row += f", contact at {float(ds['baseline_contact_time'][k]) * 1e3:.4g} ms"
            row += f" at {float(ds['baseline_approach_speed'][k]) * 1e3:.4g} mm/s"
        lines.append(row)
    bound = float(ds["temperature_bound"])
    lines.append(
        f"  peak temperature    {float(ds['peak_coil_temperature']) - 273.15:.5g} degC "
        f"(bound {bound - 273.15:.4g} degC)"
    )
    lines.append(
        f"  min holding force   {float(ds['min_holding_force']):.4g} N (required {s['holding_force']:g} N)"
    )
    if "arrival_gap" in ds:
        lines.append(
            f"  arrival             gap {float(ds['arrival_gap']) * 1e3:.3g} mm at {s['horizon']:g} s, approach "
            f"{float(ds['arrival_approach_speed']) * 1e3:.4g} mm/s (bound {s['approach_speed_max'] * 1e3:g} mm/s)"
        )
        if "landing_time" in ds and float(ds["landing_time"]) < s["horizon"] - 1e-9:
            lines.append(
                f"  first contact       at {float(ds['landing_time']) * 1e3:.4g} ms, before the arrival time, at "
                f"{float(ds['landing_speed']) * 1e3:.4g} mm/s (the arrival values above are after contact)"
            )
    errs = [
        f"{str(k).split('_')[1]} {float(ds[k]):.3g} {ds[k].attrs['units']}"
        for k in ds.data_vars
        if str(k).startswith("collocation_")
    ]
    lines.append(f"  collocation error   {', '.join(errs)} (NLP vs prediction at the nodes)")
    return lines
