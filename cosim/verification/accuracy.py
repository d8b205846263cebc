"""``cosim accuracy SCENE``: coupling error against run time for every algorithm (docs/numerics.md).

For each algorithm of a list and each macro step of a ladder ``h0, h0/2, h0/4``
the scene runs once; its outputs are compared with the monolithic reference
(:mod:`cosim.verification.reference`, the same FMUs as one CVODE system at ``rtol_ref``).

**Error** of a run (dimensionless)::

    e = max over ports p of the non-constant units, components c and times t_k of the
        common grid of |y_pc(t_k) - y_pc^ref(t_k)| / s_p,   s_p = max_{t, c} |y_pc^ref(t)|

(``s_p = 1`` in SI units for a port that is identically zero in the
reference).  The common grid is ``t0 + k·h0``, the largest step of the ladder,
on which every run records, so all runs are compared at the same times.
Adaptive algorithms run with the largest step ``h0`` as upper bound and a
ladder of tolerances instead of steps (variable ``tolerance``); their mean
step is ``stop_time / macro_steps``.  The **observed order** of an algorithm
is the least-squares slope of ``log e`` against ``log`` (mean) macro step.
The reference's own error is the same measure between the reference at
``rtol_ref`` and at ``100 · rtol_ref``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.errors import CosimError
from cosim.master import MasterSettings, Result, apply_scene_settings, global_tolerance
from cosim.verification import reference


@dataclass(frozen=True)
class Spec:
    """One algorithm of the comparison: a label and the master settings it changes."""

    label: str
    settings: dict[str, Any]

    @property
    def adaptive(self) -> bool:
        return bool(self.settings.get("adaptive", False))


DEFAULT_SPECS = (
    Spec("monolithic", {"algorithm": "monolithic"}),  # the default ("auto") of the bundled scenes
    Spec("jacobi x0", {"algorithm": "jacobi", "extrapolation": 0}),
    Spec("gauss-seidel x0", {"algorithm": "gauss-seidel", "extrapolation": 0}),
    Spec("gauss-seidel x1", {"algorithm": "gauss-seidel", "extrapolation": 1}),
    Spec("gauss-seidel x2", {"algorithm": "gauss-seidel", "extrapolation": 2}),
    Spec("newton x1", {"algorithm": "newton", "extrapolation": 1}),
    Spec("adaptive gauss-seidel x1", {"algorithm": "gauss-seidel", "extrapolation": 1, "adaptive": True}),
    Spec(
        "adaptive gauss-seidel x1 global",
        {"algorithm": "gauss-seidel", "extrapolation": 1, "adaptive": True, "tolerance_control": "global"},
    ),
)
DEFAULT_STOP_TIME = 0.15  # [s]: the guidance scene's approach and contact (104.3 ms)
DEFAULT_TOLERANCES = (1e-2, 1e-3, 1e-4)
REFERENCE_RTOL = 1e-10


def parse_spec(text: str) -> Spec:
    """``ALGORITHM[:xK][:adaptive]``, e.g. ``gauss-seidel:x1``, ``newton:x2``, ``jacobi:x0:adaptive``."""
    parts = text.split(":")
    settings: dict[str, Any] = {"algorithm": parts[0], "extrapolation": 0}
    for p in parts[1:]:
        if p.startswith("x") and p[1:].isdigit():
            settings["extrapolation"] = int(p[1:])
        elif p == "adaptive":
            settings["adaptive"] = True
        elif p == "global":  # the adaptive master with global tolerance control
            settings["adaptive"] = True
            settings["tolerance_control"] = "global"
        else:
            raise CosimError(f"--algorithms: '{text}': expected ALGORITHM[:xK][:adaptive|:global]")
    label = f"{'adaptive ' if settings.get('adaptive') else ''}{parts[0]} x{settings['extrapolation']}"
    if settings.get("tolerance_control") == "global":
        label += " global"
    return Spec(label, settings)


def grid_indices(time: np.ndarray, ref_time: np.ndarray) -> np.ndarray:
    """Indices of ``time`` in the uniform grid ``ref_time`` (a CosimError if a time is not on it)."""
    h = float(ref_time[1] - ref_time[0]) if len(ref_time) > 1 else 1.0
    idx = np.rint((time - ref_time[0]) / h).astype(int)
    ok = (idx >= 0) & (idx < len(ref_time))
    if not ok.all() or np.max(np.abs(ref_time[idx] - time)) > 1e-9 * h:
        raise CosimError("the run's output times are not on the reference grid")
    return idx


def error(
    outputs: dict[str, np.ndarray],
    time: np.ndarray,
    ref: reference.Reference,
    keys: list[str],
    common: np.ndarray | None = None,
) -> tuple[float, str]:
    """The normalised error (module docstring) and the port where it is largest.

    ``common``: the times to compare at (default: every time of the run)."""
    if common is not None:
        t_common = common[common <= time[-1] + 1e-12]
        sel = grid_indices(t_common, time)
        time = time[sel]
        outputs = {k: v[sel] for k, v in outputs.items()}
    ridx = grid_indices(time, ref.time)
    worst, where = 0.0, ""
    for key in keys:
        r = ref.outputs[key]
        scale = float(np.max(np.abs(r))) or 1.0
        e = float(np.max(np.abs(outputs[key] - r[ridx]))) / scale
        if e > worst:
            worst, where = e, key
    return worst, where


def compared_keys(assembly: builder.Assembly) -> list[str]:
    """``unit.port`` of every output of the non-constant units."""
    return global_tolerance.compared_ports(assembly.units)


def _run(assembly: builder.Assembly, settings: MasterSettings) -> Result:
    # the master, or its global-tolerance passes; units are re-initialised by the next run; closed at the end
    return global_tolerance.run(
        assembly.units, assembly.connections, settings, assembly.fixed_inputs, assembly.monitors
    )


def order(steps: np.ndarray, errors: np.ndarray) -> float:
    """Least-squares slope of ``log e`` over ``log h`` (0 when fewer than two usable points)."""
    ok = (errors > 0) & np.isfinite(errors) & (steps > 0)
    if ok.sum() < 2:
        return 0.0
    return float(np.polyfit(np.log(steps[ok]), np.log(errors[ok]), 1)[0])


def run_accuracy(
    scene: str | Path,
    stop_time: float = DEFAULT_STOP_TIME,
    steps: tuple[float, ...] | None = None,
    specs: tuple[Spec, ...] = DEFAULT_SPECS,
    tolerances: tuple[float, ...] = DEFAULT_TOLERANCES,
    rtol_ref: float = REFERENCE_RTOL,
    overrides: dict[str, Any] | None = None,
    log: Any = None,
) -> xr.Dataset:
    """The accuracy dataset of ``scene`` (dims ``algorithm``, ``macro_step``)."""
    sc = scene_mod.load(scene, overrides)
    assembly = builder.assemble(sc)
    base = apply_scene_settings(dataclasses.replace(assembly.settings), sc.master)
    base.stop_time = float(stop_time)
    h0 = float(base.step)
    if steps is None:
        steps = (2 * h0, h0, h0 / 2)
    steps = tuple(sorted((float(h) for h in steps), reverse=True))
    ratios = [steps[0] / h for h in steps]
    if any(abs(r - round(r)) > 1e-9 or round(r) & (round(r) - 1) for r in ratios):
        raise CosimError("the macro steps must be the largest divided by powers of two (e.g. 1e-3,5e-4)")
    steps = tuple(steps[0] / round(r) for r in ratios)
    if len(tolerances) < len(steps):
        raise CosimError(f"{len(steps)} tolerances needed for the adaptive rows, got {len(tolerances)}")
    h_ref = steps[-1]
    n_ref = int(round((stop_time - base.start_time) / h_ref))
    if n_ref < 1 or abs(n_ref * h_ref - (stop_time - base.start_time)) > 1e-9 * h_ref * n_ref:
        raise CosimError(f"stop time {stop_time:g} s must be a multiple of the macro steps")
    grid = base.start_time + h_ref * np.arange(n_ref + 1)
    say = log or (lambda msg: None)
    keys = compared_keys(assembly)
    try:
        ref = reference.from_assembly(assembly, grid, rtol_ref)
        ref_loose = reference.from_assembly(assembly, grid, rtol_ref * 100)
        say(f"reference: FMUs as one CVODE system, rtol {rtol_ref:g}: {ref.wall_time:.2f} s")
        common = base.start_time + steps[0] * np.arange(
            int(round((stop_time - base.start_time) / steps[0])) + 1
        )
        ref_err, ref_where = error(ref_loose.outputs, ref_loose.time, ref, keys, common)
        shape = (len(specs), len(steps))
        data = {name: np.zeros(shape) for name in _VARS}
        status = np.empty(shape, dtype=object)
        where = np.empty(shape, dtype=object)
        for i, spec in enumerate(specs):
            for j, h in enumerate(steps):
                st = dataclasses.replace(base, **spec.settings)
                if spec.adaptive:
                    st.step, st.tolerance = steps[0], float(tolerances[j])
                else:
                    st.step = h
                result = _run(assembly, st)
                e, w = error(result.outputs, result.time, ref, keys, common)
                s = result.stats
                row = {
                    "error": e,
                    "wall_time": result.wall_time,
                    "macro_steps": s["macro_steps"],
                    "rejected_steps": s["rejected_steps"],
                    "coupling_iterations": s["coupling_iterations"],
                    "rhs_evaluations": s["rhs_evaluations"],
                    "max_error_estimate": s["max_error_estimate"],
                    "tolerance": st.tolerance if spec.adaptive else 0.0,
                    "mean_step": (float(result.time[-1]) - base.start_time) / max(s["macro_steps"], 1),
                    "completed_time": float(result.time[-1]),
                    "passes": s.get("passes", 1),
                    "global_error_estimate": max(float(s.get("global_error_estimate", 0.0)), 0.0),
                }
                for name, value in row.items():
                    data[name][i, j] = value
                status[i, j], where[i, j] = result.status, w
                say(
                    f"{spec.label:28s} {'tol ' + format(st.tolerance, 'g') if spec.adaptive else 'h ' + format(h * 1e3, 'g') + ' ms':14s}"
                    f" error {e:9.3e}  wall {result.wall_time:6.2f} s  {result.status}"
                )
    finally:
        for unit in assembly.units:
            unit.close()
    orders = np.array([order(data["mean_step"][i], data["error"][i]) for i in range(len(specs))])
    ds = xr.Dataset(
        {
            name: (("algorithm", "macro_step"), data[name], {"units": u, "long_name": ln})
            for name, (u, ln) in _VARS.items()
        },
        coords={
            "algorithm": ("algorithm", [s.label for s in specs], {"long_name": "co-simulation algorithm"}),
            "macro_step": (
                "macro_step",
                np.array(steps),
                {"units": "s", "long_name": "macro step (adaptive rows: ladder position, see tolerance)"},
            ),
        },
    )
    ds["order"] = (
        "algorithm",
        orders,
        {"units": "1", "long_name": "observed order: slope of log error over log mean step"},
    )
    ds["status"] = (
        ("algorithm", "macro_step"),
        status.astype(str),
        {"units": "1", "long_name": "run status"},
    )
    ds["worst_port"] = (
        ("algorithm", "macro_step"),
        where.astype(str),
        {"units": "1", "long_name": "port of the largest error"},
    )
    ds["reference_error"] = (
        (),
        ref_err,
        {
            "units": "1",
            "long_name": f"error of the reference at rtol {rtol_ref * 100:g} against rtol {rtol_ref:g}",
        },
    )
    ds["reference_wall_time"] = ((), ref.wall_time, {"units": "s", "long_name": "wall time of the reference"})
    ds.attrs.update(
        {
            "scene_name": sc.name,
            "stop_time": float(stop_time),
            "reference": "monolithic, the FMUs as one CVODE system (cosim.verification.reference.monolithic_fmu)",
            "reference_rtol": rtol_ref,
            "reference_rtol_loose": rtol_ref * 100,
            "reference_worst_port": ref_where,
            "common_grid_step": steps[0],
            "error_definition": (__doc__ or "").split("**Error**")[1].split("The **observed")[0].strip(),
            "specs": json.dumps({s.label: s.settings for s in specs}, sort_keys=True),
            "versions": json.dumps(builder.versions(), sort_keys=True),
        }
    )
    return ds


_VARS = {
    "error": ("1", "normalised max error against the monolithic reference"),
    "wall_time": ("s", "wall time of the co-simulation"),
    "macro_steps": ("1", "accepted macro steps"),
    "rejected_steps": ("1", "rejected macro steps"),
    "coupling_iterations": ("1", "coupling iterations beyond the first sweep"),
    "rhs_evaluations": ("1", "right-hand-side evaluations of the model-exchange units"),
    "max_error_estimate": ("1", "largest error estimate of the run"),
    "tolerance": ("1", "tolerance of the adaptive master (0: fixed step)"),
    "mean_step": ("s", "mean accepted macro step"),
    "completed_time": ("s", "last time reached (stop time unless the run failed)"),
    "passes": ("1", "runs of the master (global tolerance control: passes at decreasing tolerances)"),
    "global_error_estimate": ("1", "global tolerance control: estimated error of the run (0: not global)"),
}


def markdown(ds: xr.Dataset) -> str:
    """The accuracy table, the observed orders and the reference's own error."""
    lines = [
        f"Scene `{ds.attrs['scene_name']}`, {ds.attrs['stop_time']:g} s; error against the monolithic "
        f"reference (rtol {ds.attrs['reference_rtol']:g}) at t0 + k·{ds.attrs['common_grid_step'] * 1e3:g} ms.",
        "",
        "| algorithm | macro step [ms] | tolerance | error | wall time [s] | macro steps | rejected "
        "| coupling iterations | rhs evaluations | max error estimate | passes | status |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for a in ds["algorithm"].values:
        row = ds.sel(algorithm=a)
        for j in range(ds.sizes["macro_step"]):
            r = row.isel(macro_step=j)
            tol = float(r["tolerance"])
            h = (
                f"{float(r['mean_step']) * 1e3:.4g} (mean)"
                if tol > 0
                else f"{float(r['macro_step']) * 1e3:g}"
            )
            lines.append(
                f"| {a} | {h} | {tol:g} | {float(r['error']):.3e} | {float(r['wall_time']):.3f} "
                f"| {int(r['macro_steps'])} | {int(r['rejected_steps'])} | {int(r['coupling_iterations'])} "
                f"| {int(r['rhs_evaluations'])} | {float(r['max_error_estimate']):.2e} | {int(r['passes'])} "
                f"| {r['status'].item()} |"
            )
    lines += ["", "| algorithm | observed order | error / tolerance (adaptive) |", "|---|---:|---:|"]
    for a in ds["algorithm"].values:
        ratio = _tolerance_ratios(ds, a)
        order_ = "–" if ratio else f"{float(ds['order'].sel(algorithm=a)):.2f}"
        lines.append(f"| {a} | {order_} | {ratio or '–'} |")
    lines += [
        "",
        f"Reference at rtol {ds.attrs['reference_rtol_loose']:g} against rtol {ds.attrs['reference_rtol']:g}: "
        f"error {float(ds['reference_error']):.2e} (its own accuracy); reference wall time "
        f"{float(ds['reference_wall_time']):.2f} s.",
    ]
    return "\n".join(lines)


def plot(ds: xr.Dataset, path: str | Path) -> Path:
    """Work-precision diagram: error against wall time, log-log, one line per algorithm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for k, a in enumerate(ds["algorithm"].values):
        r = ds.sel(algorithm=a)
        ax.loglog(
            r["wall_time"],
            np.maximum(r["error"], 1e-300),
            "o-",
            color=f"C{k % 10}",
            label=f"{a} (order {float(r['order']):.2f})",
        )
    ref = float(ds["reference_error"])
    if ref > 0:
        ax.axhline(
            ref,
            color="0.5",
            ls="--",
            lw=1,
            label=f"reference rtol {ds.attrs['reference_rtol_loose']:g} vs {ds.attrs['reference_rtol']:g}",
        )
    ax.set_xlabel("wall time [s]")
    ax.set_ylabel("normalised max error against the monolithic reference [1]")
    ax.set_title(f"work-precision: scene {ds.attrs['scene_name']}, {ds.attrs['stop_time']:g} s")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _tolerance_ratios(ds: xr.Dataset, algorithm: str) -> str:
    """``error / tolerance`` of an adaptive row per tolerance ("" for a fixed-step row)."""
    r = ds.sel(algorithm=algorithm)
    tol = r["tolerance"].values
    if not (tol > 0).all():
        return ""
    return ", ".join(f"{e / t:.2g}" for e, t in zip(r["error"].values, tol, strict=True))


def orders_text(ds: xr.Dataset) -> str:
    """The observed order of every fixed-step row; error / tolerance of every adaptive row."""
    lines = []
    for a in ds["algorithm"].values:
        ratio = _tolerance_ratios(ds, a)
        if ratio:
            lines.append(f"  {a:32s} error / tolerance {ratio} (tolerances {_tolerances(ds, a)})")
        else:
            lines.append(f"  {a:32s} observed order {float(ds['order'].sel(algorithm=a)):5.2f}")
    return "\n".join(lines)


def _tolerances(ds: xr.Dataset, algorithm: str) -> str:
    return ", ".join(f"{t:g}" for t in ds.sel(algorithm=algorithm)["tolerance"].values)


def finite(ds: xr.Dataset) -> bool:
    """No NaN or inf in any numeric variable."""
    return all(
        bool(np.isfinite(v.values).all()) for v in ds.data_vars.values() if np.issubdtype(v.dtype, np.number)
    )


__all__ = ["DEFAULT_SPECS", "Spec", "error", "markdown", "order", "parse_spec", "plot", "run_accuracy"]
