"""Plots of run datasets (matplotlib, Agg backend; PNG files)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402


def plot_run(ds: xr.Dataset, path: str | Path) -> Path:
    """Trajectory (top and side views), gap and coil temperature against time."""
    path = Path(path)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5))
    t = ds["time"].values
    tip = ds["tip_position"].values * 1e3
    targets = [
        str(v) for v in ds.data_vars if str(v).endswith("__position") and ds[v].dims == ("time", "xyz")
    ]
    ax = axes[0, 0]
    ax.plot(tip[:, 0], tip[:, 1], label="fingertip element")
    ax.plot(tip[0, 0], tip[0, 1], "o", color="C0", label="start")
    for name in targets:
        p = ds[name].values[0] * 1e3
        ax.plot(p[0], p[1], "*", ms=12, label=name.split("__")[0])
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="trajectory, top view")
    ax.axis("equal")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.plot(tip[:, 0], tip[:, 2])
    ax.plot(tip[0, 0], tip[0, 2], "o", color="C0")
    for name in targets:
        p = ds[name].values[0] * 1e3
        ax.plot(p[0], p[2], "*", ms=12)
    ax.set(xlabel="x [mm]", ylabel="z [mm]", title="trajectory, side view")
    ax.axis("equal")
    ax = axes[1, 0]
    ax.plot(t, ds["gap"].values * 1e3)
    ct = float(ds["contact_time"])
    if np.isfinite(ct):
        ax.axvline(ct, ls="--", color="k", lw=0.8, label=f"contact at {ct * 1e3:.1f} ms")
        ax.legend()
    ax.axhline(0, color="grey", lw=0.5)
    ax.set(xlabel="time [s]", ylabel="gap [mm]", title="gap to contact")
    ax = axes[1, 1]
    ax.plot(t, ds["coil_temperature"].values - 273.15, color="C3")
    ax.set(xlabel="time [s]", ylabel="winding temperature [°C]", title="coil temperature")
    ax2 = ax.twinx()
    ax2.plot(t, ds["coil_current"].values, color="C2", lw=0.8)
    ax2.set_ylabel("coil current [A]", color="C2")
    fig.suptitle(f"{ds.attrs.get('scene_name', '')}: {ds.attrs.get('status', '')}")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_noncontact(ds: xr.Dataset, path: str | Path) -> Path:
    """Pull against weight over the gap for both laws, the thresholds, and the plate height."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    ax = axes[0]
    gaps = ds["gap_grid"].values * 1e3
    for k, law in enumerate(ds["law"].values):
        ax.loglog(gaps, ds["pull_force"].values[k], label=f"{law} law", color=f"C{k}")
        thr = float(ds["lift_threshold_gap"].values[k])
        if np.isfinite(thr):
            ax.axvline(thr * 1e3, color=f"C{k}", ls=":", lw=1)
    ax.axhline(float(ds["plate_weight"]), color="k", ls="--", lw=1, label="plate weight")
    ax.axvline(float(ds["gap"].values[0]) * 1e3, color="grey", lw=1, label="initial gap")
    ax.set(
        xlabel="gap, pole face to magnet top [mm]", ylabel="pull on the plate [N]", title="force vs weight"
    )
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(ds["time"].values, ds["plate_height"].values * 1e3)
    ax.set(xlabel="time [s]", ylabel="plate height above the table [mm]", title=f"lift: {bool(ds['lift'])}")
    fig.suptitle(f"{ds.attrs.get('scene_name', '')}: {ds.attrs.get('status', '')}")
    return _save(fig, Path(path))


def plot_fingers(ds: xr.Dataset, path: str | Path) -> Path:
    """Tip distance against time, and both fingers' shapes (top view) at start and end."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
    ax = axes[0]
    ax.plot(ds["time"].values, ds["tip_distance"].values * 1e2)
    ax.set(xlabel="time [s]", ylabel="tip distance [cm]", title="fingertip distance")
    ax = axes[1]
    fingers = sorted({str(v).split("__")[0] for v in ds.data_vars if str(v).endswith("__node1_position")})
    for f in fingers:
        nodes = sorted(
            (
                str(v)
                for v in ds.data_vars
                if str(v).startswith(f"{f}__node") and str(v).endswith("_position")
            ),
            key=lambda s: int(s.split("__node")[1].split("_")[0]),
        )
        for k, ls in ((0, ":"), (-1, "-")):
            pts = [ds[n].values[k] for n in nodes] + [ds[f"{f}__tip_position"].values[k]]
            arr = np.array(pts) * 1e3
            ax.plot(arr[:, 0], arr[:, 1], ls, marker="o", ms=3, label=f"{f} {'start' if k == 0 else 'end'}")
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="finger shapes, top view")
    ax.axis("equal")
    ax.legend(fontsize=8)
    fig.suptitle(f"{ds.attrs.get('scene_name', '')}: {ds.attrs.get('status', '')}")
    return _save(fig, Path(path))


def plot(ds: xr.Dataset, path: str | Path) -> Path | None:
    """The plot that fits the dataset's scene (None if there is nothing to plot)."""
    if "pull_force" in ds:
        return plot_noncontact(ds, path)
    if "tip_distance" in ds:
        return plot_fingers(ds, path)
    if "tip_position" in ds and "gap" in ds:
        return plot_run(ds, path)
    if "funnel_position" in ds:
        return plot_funnel(ds, path)
    if "holding_force" in ds:
        return plot_thin_object(ds, path)
    return None


def plot_funnel(ds: xr.Dataset, path: str | Path) -> Path:
    """Energy maps of the neighbourhoods (heat-coloured points) and the funnel sequence."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    pos = ds["funnel_position"].values * 1e3
    pts = ds["map_points"].values * 1e3
    spread = np.ptp(pos, axis=0)
    i, j = np.argsort(spread)[-2:][::-1] if spread.max() > 0 else (0, 2)
    i, j = sorted((int(i), int(j)))
    ax = axes[0]
    energy = ds["energy_map"].values
    sc = None
    for k in range(pts.shape[0]):
        sc = ax.scatter(pts[k, :, i], pts[k, :, j], c=energy[k], s=6, cmap="coolwarm")
    ax.plot(pos[:, i], pos[:, j], "k.-", lw=1, label="p_t")
    ax.plot(0, 0, "*", color="purple", ms=14, label="fixed magnet")
    circle = plt.Circle((0, 0), float(ds["contact_distance"]) * 1e3, fill=False, ls="--", color="grey")
    ax.add_patch(circle)
    names = "xyz"
    ax.set(xlabel=f"{names[i]} [mm]", ylabel=f"{names[j]} [mm]", title="energy on each neighbourhood")
    ax.axis("equal")
    ax.legend(fontsize=8)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="potential energy U [J]")
    ax = axes[1]
    ax.plot(ds["step"].values, ds["funnel_energy"].values, "o-")
    ax.set(xlabel="funnel step t", ylabel="U(p_t) [J]", title="energy along the sequence")
    fig.suptitle(str(ds.attrs.get("outcome", "")), fontsize=9)
    return _save(fig, Path(path))


def plot_thin_object(ds: xr.Dataset, path: str | Path) -> Path:
    """Holding force against thickness, the force that holds the weight, the largest thickness."""
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    t = ds["thickness"].values * 1e3
    ax.semilogy(t, ds["holding_force"].values, label="holding (normal) force")
    ax.axhline(float(ds["required_normal_force"]), color="k", ls="--", lw=1, label="m g / (2 mu)")
    t_star = float(ds["max_thickness"])
    if np.isfinite(t_star):
        ax.axvline(t_star * 1e3, color="C3", ls=":", label=f"largest thickness {t_star * 1e3:.2f} mm")
    ax.set(
        xlabel="object thickness [mm]", ylabel="force [N]", title="thin object between two fingertip coils"
    )
    ax.legend(fontsize=8)
    return _save(fig, Path(path))
