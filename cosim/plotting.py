"""Plots of run datasets (matplotlib, Agg backend; PNG files)."""

from __future__ import annotations

from pathlib import Path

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
