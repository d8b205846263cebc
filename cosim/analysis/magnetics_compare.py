"""Dipole vs finite-size magnetics: ``cosim magnetics compare`` and scene reruns (docs/magnetics.md).

:func:`compare` computes the force and torque between the paper's element
pairs (coil-N52, coil-coil, N52-N52) with the dipole law and the exact
finite-size law (:mod:`cosim_models.finite`) against the centre distance, in
four relative poses, and against the relative orientation at fixed
distances.  :func:`markdown_table` gives the relative error of the dipole
force at 5, 10, 15, 20, 30, 40 and 60 mm, :func:`plot` the figure.

:func:`rerun_scene` runs a scene three ways (its dipole magnetics, the
finite unit in direct mode, and in map mode with the map built over the
poses the dipole run explored) and reports how much the outcomes move.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
from cosim_models import finite as fin  # noqa: E402
from cosim_models.magnetics import (  # noqa: E402
    cylinder_volume,
    dipole_force,
    dipole_torque,
    electromagnet_moment,
    permanent_magnet_moment,
)

from cosim.config import params  # noqa: E402

TABLE_DISTANCES = (0.005, 0.010, 0.015, 0.020, 0.030, 0.040, 0.060)
"""Centre distances [m] of the markdown table."""

NOMINAL_CURRENT = 0.41
"""Coil current [A] of the comparison (the paper's operating current)."""

CONFIGURATIONS = {
    # name: (theta [rad], tilt of b's axis [rad] in the plane of r), description
    "axial": (0.0, 0.0, "on the common axis, axes parallel (attracting)"),
    "lateral": (0.5 * math.pi, 0.0, "side by side, axes parallel (repelling)"),
    "oblique": (0.25 * math.pi, 0.0, "centre line at 45 deg to the axes, axes parallel"),
    "tilted": (0.0, math.radians(30.0), "on a's axis, b's axis tilted by 30 deg"),
}

SWEEP_DISTANCES = (0.020, 0.040)
"""Centre distances [m] of the orientation sweep (b on a's axis, b's axis tilted 0-90 deg)."""

COMPARE_MESH = fin.Mesh(magnet_cells=512, core_cells=512, loop_segments=48)
"""Mesh of the comparison; the error estimate is the change from a 2x coarser mesh."""


def elements() -> dict[str, tuple[fin.Geometry, float]]:
    """The paper's elements: geometry and moment [A·m²] (coil at :data:`NOMINAL_CURRENT`)."""
    cv = params.load("paper_coil", "coil").values
    mv = params.load("n52_d10h5", "permanent_magnet").values
    coil = fin.coil_geometry(cv)
    m_coil = electromagnet_moment(
        NOMINAL_CURRENT,
        cv["turns"],
        cv["area"],
        cv["core_remanence"],
        cv["core_volume"],
        cv["core_current_scale"],
    )
    m_mag = permanent_magnet_moment(mv["remanence"], cylinder_volume(mv["diameter"], mv["height"]))
    return {"coil": (coil, float(m_coil)), "N52": (fin.magnet_geometry(mv), float(m_mag))}


PAIRS = (("coil", "N52"), ("coil", "coil"), ("N52", "N52"))
"""(source, target) of each pair; the target is the meshed body."""


def _poses(theta: float, tilt: float, d: np.ndarray) -> np.ndarray:
    return np.vstack([d, np.full_like(d, theta), np.full_like(d, math.sin(tilt)), np.zeros_like(d)])


def _evaluate(
    source: tuple[fin.Geometry, float], target: tuple[fin.Geometry, float], q: np.ndarray, mesh: fin.Mesh
) -> dict[str, np.ndarray]:
    (gs, ms), (gt, mt) = source, target
    r, ub = fin.local_geometry(q)
    ez = np.zeros_like(r)
    ez[2] = 1.0
    coarse = dataclasses.replace(
        mesh,
        magnet_cells=max(1, mesh.magnet_cells // 8),
        core_cells=max(1, mesh.core_cells // 8),
        loop_segments=max(4, mesh.loop_segments // 2),
    )
    F, T = fin.pair_force_torque(gs, gt, ms, mt, q, mesh)
    Fc, Tc = fin.pair_force_torque(gs, gt, ms, mt, q, coarse)
    over = fin.overlap(gs, gt, q)
    nan = np.where(over, np.nan, 1.0)[:, None]
    return {
        "force_finite": F * nan,
        "torque_finite": T * nan,
        "force_dipole": dipole_force(ms * ez, mt * ub, r).T,
        "torque_dipole": dipole_torque(ms * ez, mt * ub, r).T,
        "force_mesh_error": (np.linalg.norm(F - Fc, axis=1) / np.linalg.norm(F, axis=1)) * nan[:, 0],
        "touching": fin.touching_distance(gs, gt, q),
    }


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| / |b| along the last axis (NaN where |b| is 0)."""
    nb = np.linalg.norm(b, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(nb > 0, np.linalg.norm(a - b, axis=-1) / nb, np.nan)


def compare(
    distances: np.ndarray | None = None,
    mesh: fin.Mesh | None = None,
    tilts: np.ndarray | None = None,
) -> xr.Dataset:
    """Dipole vs finite force and torque for the paper's pairs; the dataset of ``cosim magnetics compare``.

    ``distances`` [m] (default 5-300 mm, with :data:`TABLE_DISTANCES`),
    ``tilts`` [rad] of the orientation sweep (default 0-90 deg in 10 deg).
    Finite values are NaN where the bodies would interpenetrate.
    """
    mesh = mesh or COMPARE_MESH
    if distances is None:
        distances = np.unique(np.concatenate([np.geomspace(0.005, 0.3, 36), TABLE_DISTANCES]))
    if tilts is None:
        tilts = np.radians(np.arange(0.0, 91.0, 10.0))
    d = np.asarray(distances, dtype=float)
    el = elements()
    shape = (len(PAIRS), len(CONFIGURATIONS), len(d))
    out: dict[str, np.ndarray] = {}
    for i, (a, b) in enumerate(PAIRS):
        for j, (theta, tilt, _) in enumerate(CONFIGURATIONS.values()):
            res = _evaluate(el[a], el[b], _poses(theta, tilt, d), mesh)
            for key, val in res.items():
                out.setdefault(key, np.full(shape + val.shape[1:], np.nan))[i, j] = val
    sweep: dict[str, np.ndarray] = {}
    for i, (a, b) in enumerate(PAIRS):
        for j, ds in enumerate(SWEEP_DISTANCES):
            q = np.vstack(
                [np.full_like(tilts, ds), np.zeros_like(tilts), np.sin(tilts), np.zeros_like(tilts)]
            )
            res = _evaluate(el[a], el[b], q, mesh)
            for key, val in res.items():
                arr = sweep.setdefault(
                    key, np.full((len(PAIRS), len(SWEEP_DISTANCES), len(tilts)) + val.shape[1:], np.nan)
                )
                arr[i, j] = val
    pair_names = [f"{a}-{b}" for a, b in PAIRS]
    dims = ("pair", "configuration", "distance")
    sdims = ("pair", "sweep_distance", "tilt")
    ds_ = xr.Dataset(
        coords={
            "pair": ("pair", pair_names, {"long_name": "element pair (source-target)"}),
            "configuration": ("configuration", list(CONFIGURATIONS), {"long_name": "relative pose"}),
            "distance": ("distance", d, {"units": "m", "long_name": "centre distance"}),
            "xyz": ("xyz", ["rho", "phi", "z"], {"long_name": "component in the source's local frame"}),
            "sweep_distance": (
                "sweep_distance",
                list(SWEEP_DISTANCES),
                {"units": "m", "long_name": "centre distance of the orientation sweep"},
            ),
            "tilt": (
                "tilt",
                tilts,
                {"units": "rad", "long_name": "tilt of the target's axis from the source's"},
            ),
        }
    )
    names = {
        "force_finite": ("N", "finite-size force on the target"),
        "torque_finite": ("N.m", "finite-size torque on the target about its centre"),
        "force_dipole": ("N", "dipole force on the target"),
        "torque_dipole": ("N.m", "dipole torque on the target"),
        "force_mesh_error": ("1", "estimated relative mesh error of the finite force"),
        "touching": ("m", "centre distance at which the bodies touch"),
    }
    for key, (unit, long_name) in names.items():
        for store, dd, suffix in ((out, dims, ""), (sweep, sdims, "_sweep")):
            val = store[key]
            ds_[key + suffix] = (
                dd + (("xyz",) if val.ndim == 4 else ()),
                val,
                {"units": unit, "long_name": long_name},
            )
    for store, dd, suffix in ((out, dims, ""), (sweep, sdims, "_sweep")):
        ds_["force_error" + suffix] = (
            dd,
            _rel(store["force_dipole"], store["force_finite"]),
            {"units": "1", "long_name": "|F_dipole - F_finite| / |F_finite|"},
        )
        # torques that vanish by symmetry (axial, lateral) are numerical zeros: no relative error
        arm = d[None, None, :] if suffix == "" else np.asarray(SWEEP_DISTANCES)[None, :, None]
        lever = np.linalg.norm(store["force_finite"], axis=-1) * arm
        zero = np.linalg.norm(store["torque_finite"], axis=-1) < 1e-9 * lever
        ds_["torque_error" + suffix] = (
            dd,
            np.where(zero, np.nan, _rel(store["torque_dipole"], store["torque_finite"])),
            {"units": "1", "long_name": "|tau_dipole - tau_finite| / |tau_finite| (NaN where tau = 0)"},
        )
    el_attrs = {k: {"geometry": str(g), "moment_A_m2": m} for k, (g, m) in el.items()}
    ds_.attrs.update(
        {
            "description": "dipole vs finite-size (magpylib) magnetic force and torque, paper's element pairs",
            "coil_current_A": NOMINAL_CURRENT,
            "elements": str(el_attrs),
            "mesh": str(vars(mesh)),
            "configurations": str({k: v[2] for k, v in CONFIGURATIONS.items()}),
            "magpylib": _magpylib_version(),
        }
    )
    return ds_


def _magpylib_version() -> str:
    import magpylib

    return str(magpylib.__version__)


def _cell(err: float, over: bool) -> str:
    if over:
        return "overlap"
    if not np.isfinite(err):
        return "–"
    return f"{100 * err:.1f} %"


def markdown_table(ds: xr.Dataset) -> str:
    """Relative error of the dipole force (and torque, where it is not zero) at :data:`TABLE_DISTANCES`."""
    cols = [float(x) for x in TABLE_DISTANCES]
    head = "| pair | pose | quantity | " + " | ".join(f"{1e3 * c:g} mm" for c in cols) + " |"
    lines = [head, "|" + "---|" * (3 + len(cols))]
    for pair in ds["pair"].values:
        for conf in ds["configuration"].values:
            sel = ds.sel(pair=pair, configuration=conf)
            rows = [("force", sel["force_error"])]
            if np.isfinite(sel["torque_error"].values).any():
                rows.append(("torque", sel["torque_error"]))
            for qty, var in rows:
                cells = []
                for c in cols:
                    k = int(np.argmin(np.abs(ds["distance"].values - c)))
                    over = bool(c < float(sel["touching"].values[k]) * (1 - 1e-9))
                    cells.append(_cell(float(var.values[k]), over))
                lines.append(f"| {pair} | {conf} | {qty} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(ds: xr.Dataset, path: str | Path) -> Path:
    """Finite/dipole force ratio against distance (per pose), and torque against tilt, per pair."""
    path = Path(path)
    fig, axes = plt.subplots(2, len(ds["pair"]), figsize=(13, 7.5), squeeze=False)
    d = ds["distance"].values * 1e3
    tilt = np.degrees(ds["tilt"].values)
    for i, pair in enumerate(ds["pair"].values):
        ax = axes[0, i]
        for j, conf in enumerate(ds["configuration"].values):
            sel = ds.sel(pair=pair, configuration=conf)
            ratio = np.linalg.norm(sel["force_finite"].values, axis=-1) / np.linalg.norm(
                sel["force_dipole"].values, axis=-1
            )
            ax.semilogx(d, ratio, color=f"C{j}", label=str(conf))
        ax.axhline(1.0, color="grey", lw=0.6)
        ax.axhspan(0.99, 1.01, color="grey", alpha=0.15, lw=0)
        ax.set(xlabel="centre distance [mm]", ylabel="|F finite| / |F dipole|", title=str(pair))
        ax.set_xticks([5, 10, 20, 50, 100, 300], ["5", "10", "20", "50", "100", "300"])
        ax.minorticks_off()
        ax.legend(fontsize=8)
        ax = axes[1, i]
        for j, sd in enumerate(ds["sweep_distance"].values):
            sel = ds.sel(pair=pair, sweep_distance=sd)
            tf = np.linalg.norm(sel["torque_finite_sweep"].values, axis=-1)
            td = np.linalg.norm(sel["torque_dipole_sweep"].values, axis=-1)
            ax.plot(tilt, tf * 1e3, color=f"C{j}", label=f"finite, {sd * 1e3:g} mm")
            ax.plot(tilt, td * 1e3, "--", color=f"C{j}", label=f"dipole, {sd * 1e3:g} mm")
        ax.set(
            xlabel="tilt of the target's axis [deg]",
            ylabel="|torque on target| [mN·m]",
            title=f"{pair}: torque",
        )
        ax.legend(fontsize=8)
    fig.suptitle(f"dipole vs finite size, coil at {ds.attrs['coil_current_A']:g} A")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------- scene reruns


def _outcomes(result: Any, scene: Any) -> dict[str, float]:
    from cosim.assembly import results

    ds = results.to_dataset(result, {}, scene.report)
    keys = ("contact_time", "final_gap", "final_tip_distance", "initial_tip_distance")
    return {k: float(ds[k]) for k in keys if k in ds}


def _touch_time(
    maps_geometry: dict[str, fin.Geometry], elements: list[Any], unit: Any, u: np.ndarray, t: np.ndarray
) -> float:
    """First time [s] the real bodies of the first pair touch (clearance reaches 0), NaN if never."""
    from cosim.units import finite as fb

    a, b = elements[0], elements[1]
    s, tt = fb.roles(a.name, b.name, maps_geometry)
    q = fb.pair_poses(a.name, b.name, maps_geometry, fb.element_poses(unit, u, elements))
    clear = q[0] - fin.touching_distance(maps_geometry[s], maps_geometry[tt], q)
    hit = np.nonzero(clear <= 0.0)[0]
    return float(t[hit[0]]) if len(hit) else float("nan")


def _final_mesh_error(
    geometry: dict[str, fin.Geometry], elements: list[Any], unit: Any, u: np.ndarray, mesh: fin.Mesh
) -> dict[str, float]:
    """Estimated mesh error (relative force) of each pair at the last pose of a run (usually contact)."""
    from cosim.units import finite as fb

    out: dict[str, float] = {}
    poses = fb.element_poses(unit, u[-1:], elements)
    for k, a in enumerate(elements):
        for b in elements[k + 1 :]:
            s, t = fb.roles(a.name, b.name, geometry)
            q, _ = fin.admissible(geometry[s], geometry[t], fb.pair_poses(a.name, b.name, geometry, poses))
            out[f"{s}-{t}"] = float(fin.mesh_error(geometry[s], geometry[t], q, mesh)[0][0])
    return out


def rerun_scene(
    name: str,
    stop_time: float | None = None,
    map_grid: tuple[int, int, int, int] = (12, 12, 8, 8),
    mesh: fin.Mesh | None = None,
    modes: tuple[str, ...] = ("dipole", "direct", "map"),
    loops: int = 20,
) -> dict[str, Any]:
    """Run scene ``name`` with the dipole law and the finite law (direct and map mode).

    Returns per mode the outcomes (``contact_time`` [s], ``final_gap`` [m],
    ``final_tip_distance`` [m] where the scene reports tips), ``touch_time``
    [s] (first time the real bodies touch), ``wall_time`` [s], for the direct
    mode the share of evaluations in overlap and the mesh error estimate at
    the last pose (``mesh_error_final``), for the map its stated errors and the fraction of the finite run's poses inside
    its box (``coverage``).  The map is built over the poses of the dipole run.
    ``loops``: current loops per coil winding.
    """
    from cosim.assembly import builder
    from cosim.config import scene as scene_mod
    from cosim.units import finite as fb

    sc = scene_mod.load(name)
    mag_name = next(n for n, p in sc.parts.items() if p["type"] == "magnetics")
    part = sc.parts[mag_name]
    out: dict[str, Any] = {"scene": name, "modes": {}}
    base = builder.assemble(sc, stop_time=stop_time)
    dip_unit = next(u for u in base.units if u.name == mag_name)
    els = fb.scene_elements(base.parameter_sets, part["elements"])
    geometry = fb.geometry_from_parameter_sets(base.parameter_sets, part["elements"], loops)
    t0 = time.perf_counter()
    res = builder.simulate(base)
    out["modes"]["dipole"] = {
        **_outcomes(res, sc),
        "wall_time": time.perf_counter() - t0,
        "status": res.status,
    }
    u_dip = fb.unit_inputs(base, res, dip_unit)
    out["modes"]["dipole"]["touch_time"] = _touch_time(geometry, els, dip_unit, u_dip, res.time)
    units: dict[str, Any] = {}
    if "direct" in modes:
        units["direct"] = fb.finite_unit(
            mag_name, els, part["contact_stiffness"], part["contact_damping"], geometry, mesh
        )
    maps = None
    if "map" in modes:
        t1 = time.perf_counter()
        maps = fb.build_maps(els, geometry, fb.element_poses(dip_unit, u_dip, els), mesh, n=map_grid)
        out["map_build_time"] = time.perf_counter() - t1
        out["maps"] = {f"{k[0]}-{k[1]}": m.describe() for k, m in maps.items()}
        units["map"] = fb.finite_unit(
            mag_name, els, part["contact_stiffness"], part["contact_damping"], geometry, mesh, maps
        )
    for mode, unit in units.items():
        asm = builder.assemble(sc, stop_time=stop_time)
        asm.units = [unit if x.name == mag_name else x for x in asm.units]
        t0 = time.perf_counter()
        r = builder.simulate(asm)
        rec = {**_outcomes(r, sc), "wall_time": time.perf_counter() - t0, "status": r.status}
        u = fb.unit_inputs(asm, r, unit)
        rec["touch_time"] = _touch_time(geometry, els, unit, u, r.time)
        if isinstance(unit, fb.FiniteDirectUnit):
            rec["overlap_fraction"] = unit.diagnostics["overlaps"] / max(1, unit.diagnostics["evaluations"])
            rec["mesh_error_final"] = _final_mesh_error(geometry, els, unit, u, unit.mesh)
        if mode == "map" and maps is not None:
            rec["coverage"] = fb.coverage(maps, els, fb.element_poses(unit, u, els))
        out["modes"][mode] = rec
    return out


def rerun_markdown(runs: list[dict[str, Any]]) -> str:
    """A markdown table of :func:`rerun_scene` results (times in ms, distances in mm)."""

    def fmt(x: Any, scale: float) -> str:
        return f"{x * scale:.2f}" if isinstance(x, float) and math.isfinite(x) else "–"

    lines = [
        "| scene | law | contact time [ms] | bodies touch [ms] | final gap [mm] | final tip distance [mm] | wall time [s] |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for run in runs:
        for mode, rec in run["modes"].items():
            law = {"dipole": "dipole", "direct": "finite (direct)", "map": "finite (map)"}[mode]
            lines.append(
                f"| {run['scene']} | {law} | {fmt(rec.get('contact_time'), 1e3)} | {fmt(rec.get('touch_time'), 1e3)} | "
                f"{fmt(rec.get('final_gap'), 1e3)} | {fmt(rec.get('final_tip_distance'), 1e3)} | {rec['wall_time']:.1f} |"
            )
    return "\n".join(lines) + "\n"
