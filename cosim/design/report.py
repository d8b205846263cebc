"""The design dataset and figure (docs/design.md, "Outputs").

Dimension ``candidate``: every design the search evaluated (its variables, derived properties,
predicted margin, predicted and co-simulated success rates); dimension ``check``: every point
co-simulated (which design, offset, pressure, predicted margin, co-simulated outcome).  Units in
``attrs["units"]`` of every variable.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr

from cosim.assembly.results import write as write_dataset
from cosim.design import optimise as opt
from cosim.design import verify as ver
from cosim.design.spec import Spec

if TYPE_CHECKING:
    from cosim.design.baseline import Baseline
    from cosim.design.run import Check

CANDIDATE_VARS = {  # name: (units, long_name)
    "magnet_diameter": ("m", "magnet diameter"),
    "magnet_height": ("m", "magnet height"),
    "turns": ("1", "coil turns"),
    "wire_diameter": ("m", "bare wire diameter"),
    "wire_overall": ("m", "enamelled wire diameter"),
    "core_diameter": ("m", "core diameter"),
    "core_length": ("m", "core (and coil) length"),
    "current": ("A", "drive current (boost_hold: during the boost)"),
    "hold_current": ("A", "current after the boost (boost_hold schedule; NaN: constant current)"),
    "boost_time": ("s", "duration of the boost at the start of each hold (NaN: constant current)"),
}
METRIC_VARS = {
    "mass": ("kg", "fingertip coil mass (copper + core)"),
    "R20": ("Ohm", "winding resistance at 20 degC"),
    "L": ("H", "inductance"),
    "C_th": ("J/K", "thermal capacity"),
    "R_th": ("K/W", "thermal resistance to ambient"),
    "outer_diameter": ("m", "coil outer diameter"),
    "T_peak": ("K", "peak winding temperature over the duty (periodic steady state)"),
    "voltage": ("V", "supply voltage needed at the peak temperature"),
    "energy": ("J", "Joule energy of one hold (at the peak-temperature resistance)"),
    "magnet_mass": ("kg", "magnet mass"),
    "m_coil": ("A.m2", "coil moment at the drive current"),
    "m_hold": ("A.m2", "coil moment at the hold current (NaN: constant current)"),
    "hold_margin": ("1", "predicted worst-case hold margin at contact (NaN: constant current)"),
    "m_target": ("A.m2", "magnet moment (grade's minimum remanence)"),
    "margin": (
        "1",
        "predicted worst-case capture margin over the sample points it was searched for (the spec's region, "
        "or a baseline's cube or point)",
    ),
    "feasible": ("1", "1: meets every constraint and the required margin"),
}


def _check_rates(checks: list[Check]) -> dict[int, tuple[float, float, float]]:
    out = {}
    for ch in checks:
        if ch.candidate is not None:
            ct = ch.study["contact_time"].values
            worst = float(np.max(ct)) if np.all(np.isfinite(ct)) else math.inf
            out[id(ch.candidate)] = (float(np.mean(ch.cosim_success)), worst, ch.agreement)
    return out


def dataset(
    spec: Spec,
    chosen: opt.Candidate,
    front: list[opt.Candidate],
    cands: list[opt.Candidate],
    checks: list[Check],
    base: Baseline | None,
) -> xr.Dataset:
    """The design dataset (module docstring)."""
    roles: dict[int, str] = {id(c): "search" for c in cands}
    for c in front:
        roles[id(c)] = "front"
    pool = list(cands)
    if base is not None:
        for found, role in ((base.designed, "equal_mass"), (base.lightest, "lightest")):
            if found is not None:
                roles[id(found)] = role
        pool += [c for c in base.candidates if id(c) not in {id(x) for x in pool}]
    roles[id(chosen)] = "chosen"
    main = checks[0].points
    rates = _check_rates(checks)
    n = len(pool)
    data: dict[str, Any] = {}
    for name, (unit, long) in CANDIDATE_VARS.items():
        data[name] = (
            "candidate",
            [math.nan if getattr(c, name) is None else getattr(c, name) for c in pool],
            {"units": unit, "long_name": long},
        )
    for name, (unit, long) in METRIC_VARS.items():
        data[name] = (
            "candidate",
            [c.metrics.get(name, math.nan) for c in pool],
            {"units": unit, "long_name": long},
        )
    data["grade"] = ("candidate", [c.grade.name for c in pool], {"long_name": "magnet grade"})
    data["stage"] = ("candidate", [c.stage for c in pool], {"long_name": "search stage"})
    data["role"] = ("candidate", [roles.get(id(c), "baseline") for c in pool], {"long_name": "role"})
    pred_rate = [
        float(np.mean(ver.predicted_margins(spec, c, main) >= spec.verify["predict_margin"]))
        if roles.get(id(c), "baseline") != "search"
        else math.nan
        for c in pool
    ]
    data["predicted_success_rate"] = (
        "candidate",
        pred_rate,
        {"units": "1", "long_name": "predicted success rate on the design's verification points"},
    )
    cs = [rates.get(id(c), (math.nan, math.nan, math.nan)) for c in pool]
    data["cosim_success_rate"] = (
        "candidate",
        [r[0] for r in cs],
        {
            "units": "1",
            "long_name": "co-simulated success rate on its verification points (NaN: not co-simulated)",
        },
    )
    data["cosim_worst_contact_time"] = (
        "candidate",
        [r[1] for r in cs],
        {
            "units": "s",
            "long_name": "latest contact over its verification points (inf: a point without contact)",
        },
    )
    data["agreement"] = (
        "candidate",
        [r[2] for r in cs],
        {
            "units": "1",
            "long_name": "fraction of its verification points where criterion and co-simulation agree",
        },
    )
    labels, offs, press, pm, psucc, csucc, ctime, peak = [], [], [], [], [], [], [], []
    for ch in checks:
        k = len(ch.predicted)
        labels += [ch.label] * k
        offs += list(ch.points.offsets)
        press += list(ch.points.pressures)
        pm += list(ch.predicted)
        psucc += list(ch.predicted_success.astype(float))
        csucc += list(ch.cosim_success.astype(float))
        ctime += list(ch.study["contact_time"].values)
        peak += list(ch.study["peak_coil_temperature"].values)
    data["check_design"] = (
        "check",
        labels,
        {"long_name": "which design the point checks (design, paper, equal_mass, lightest)"},
    )
    data["check_offset"] = (
        ("check", "xyz"),
        np.array(offs).reshape(-1, 3),
        {"units": "m", "long_name": "target offset"},
    )
    data["check_pressure"] = ("check", press, {"units": "Pa", "long_name": "finger pressure"})
    masses = [
        m
        for ch in checks
        for m in (ch.points.masses if ch.points.masses is not None else [math.nan] * len(ch.predicted))
    ]
    data["check_mass"] = (
        "check",
        masses,
        {"units": "kg", "long_name": "object mass (lift designs; NaN: capture)"},
    )
    data["predicted_margin"] = ("check", pm, {"units": "1", "long_name": "capture margin (criterion)"})
    data["predicted_success"] = (
        "check",
        psucc,
        {"units": "1", "long_name": "1: the criterion predicts capture"},
    )
    data["cosim_success"] = (
        "check",
        csucc,
        {"units": "1", "long_name": "1: contact within the stop time below the class limit (co-simulation)"},
    )
    data["contact_time"] = (
        "check",
        ctime,
        {"units": "s", "long_name": "contact time (co-simulation; NaN: no contact)"},
    )
    data["peak_coil_temperature"] = (
        "check",
        peak,
        {"units": "K", "long_name": "peak winding temperature of the run"},
    )
    ds = xr.Dataset(
        data, coords={"candidate": np.arange(n), "check": np.arange(len(labels)), "xyz": ["x", "y", "z"]}
    )
    main_check = checks[0]
    success = float(np.mean(main_check.cosim_success))
    verified = success == 1.0 and main_check.agreement >= spec.verify["agreement"]
    ds.attrs.update(
        spec_source=spec.source,
        spec_text=spec.text,
        scene_name=spec.scene.name,
        objective=spec.objective or "",
        pareto=json.dumps(list(spec.pareto) if spec.pareto else []),
        chosen=ver.describe(chosen),
        chosen_index=int(next(i for i, c in enumerate(pool) if c is chosen)),
        verified=int(verified),
        cosim_success_rate=success,
        agreement=main_check.agreement,
        agreement_required=float(spec.verify["agreement"]),
        disagreements=json.dumps([d for ch in checks for d in ch.disagreements()]),
        failures=json.dumps([f for ch in checks for f in ch.failures()]),
        insulation_class=spec.constraints["insulation_class"],
        temperature_limit=spec.temperature_limit,
        summary=json.dumps(summary_lines(spec, chosen, checks, base)),
    )
    if base is not None:
        ds.attrs["baseline"] = json.dumps(
            {
                "center_m": base.center.tolist(),
                "paper_mass_kg": base.paper_mass,
                "paper_halfwidth_m": base.paper_halfwidth,
                "designed_halfwidth_m": base.designed_halfwidth,
                "designed_mass_kg": base.designed.metrics["mass"] if base.designed else None,
                "lightest_mass_kg": base.lightest.metrics["mass"] if base.lightest else None,
            }
        )
    return ds


def summary_lines(spec: Spec, chosen: opt.Candidate, checks: list[Check], base: Baseline | None) -> list[str]:
    """The report's lines: the design, its numbers, verification of every check, the baseline."""
    from cosim.design import baseline as bl

    m = chosen.metrics
    lines = [
        f"chosen design: {ver.describe(chosen)}",
        f"  coil {m['mass'] * 1e3:.4g} g, R20 {m['R20']:.4g} Ohm, L {m['L'] * 1e3:.4g} mH, outer diameter "
        f"{m['outer_diameter'] * 1e3:.4g} mm; peak winding {m['T_peak'] - 273.15:.4g} degC over the duty "
        f"(class {spec.constraints['insulation_class']} {spec.temperature_limit - 273.15:g} degC); supply "
        f"{m['voltage']:.4g} V; {m['energy']:.4g} J per hold; predicted worst-case margin {m['margin']:.3g}",
    ]
    for ch in checks:
        lines.append(
            f"  {ch.label}: co-simulation closes {int(ch.cosim_success.sum())} of {len(ch.predicted)} points; "
            f"the criterion agrees on {ch.agreement * 100:.0f} %"
        )
    if base is not None:
        lines += bl.summary(base)
    return lines


def write(ds: xr.Dataset, path: Path) -> Path:
    """Write the dataset (HDF5 via h5netcdf, like every cosim dataset)."""
    write_dataset(ds, path)
    return path


def plot(ds: xr.Dataset, path: Path) -> Path:
    """Candidates (mass against predicted margin, the front and the chosen design) and the checks
    (predicted margin against co-simulated contact time)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.5))
    mass, margin, role = ds["mass"].values * 1e3, ds["margin"].values, ds["role"].values
    feas = ds["feasible"].values == 1
    ax.scatter(mass[feas], margin[feas], s=14, c="tab:blue", label="feasible candidates")
    ax.scatter(mass[~feas], margin[~feas], s=14, c="tab:gray", marker="x", label="infeasible candidates")
    front = np.flatnonzero((role == "front") | (role == "chosen"))
    if len(front) > 2:
        order = front[np.argsort(mass[front])]
        ax.plot(mass[order], margin[order], "-", c="tab:orange", label="Pareto front")
    for r, style in (("equal_mass", "s"), ("lightest", "D")):
        k = np.flatnonzero(role == r)
        if len(k):
            ax.scatter(
                mass[k],
                margin[k],
                s=50,
                marker=style,
                facecolors="none",
                edgecolors="k",
                label=r.replace("_", " "),
            )
    chosen = int(ds.attrs["chosen_index"])
    ax.scatter([mass[chosen]], [margin[chosen]], s=160, marker="*", c="tab:red", label="chosen")
    if "baseline" in ds.attrs:
        b = json.loads(ds.attrs["baseline"])
        ax.axvline(b["paper_mass_kg"] * 1e3, ls=":", c="k", label="paper coil mass")
    ax.axhline(0, c="k", lw=0.5)
    ax.set_xlabel("fingertip coil mass [g]")
    ax.set_ylabel("worst-case capture margin [1]")
    ax.set_title("candidates (criterion)")
    ax.legend(fontsize=7)
    ct = ds["contact_time"].values * 1e3
    ok = ds["cosim_success"].values == 1
    shown = np.where(np.isfinite(ct), ct, np.nanmax(np.where(np.isfinite(ct), ct, 0)) * 1.1 + 1)
    for lab in dict.fromkeys(ds["check_design"].values):
        sel = ds["check_design"].values == lab
        bx.scatter(ds["predicted_margin"].values[sel], shown[sel], s=24, label=str(lab))
    bx.scatter(
        ds["predicted_margin"].values[~ok],
        shown[~ok],
        s=80,
        facecolors="none",
        edgecolors="r",
        label="no contact in time",
    )
    bx.axvline(0, c="k", lw=0.5)
    bx.set_xlabel("predicted capture margin [1]")
    bx.set_ylabel("co-simulated contact time [ms]")
    bx.set_title("verification by co-simulation")
    bx.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
