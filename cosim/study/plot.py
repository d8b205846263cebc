"""The success map of a study over two swept parameters (``cosim study``'s PNG)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

_DISPLAY = {"m": (1e3, "mm"), "s": (1e3, "ms")}


def plot_success_map(ds: xr.Dataset, path: str | Path) -> Path | None:
    """For two numeric swept parameters: ``success`` (green: met, red: not met, grey: no result)
    or, without success criteria, the status (green: ok), with the first metric written in each
    cell.  Returns None (no plot) when the study does not have two numeric parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [p["name"] for p in json.loads(ds.attrs["parameters"])]
    if len(names) != 2 or any(ds[n].ndim != 1 or ds[n].dtype.kind not in "fiu" for n in names):
        return None
    metric = json.loads(ds.attrs["metrics"])[0]
    if "success" in ds:
        value, what = ds["success"], "success (green: met, red: not met, grey: no result)"
    else:
        value = xr.where(ds["status"] == "ok", 1.0, 0.0).where(ds["status"] != "pending")
        what = "status (green: ok, red: failed or stopped)"

    def scaled(da: xr.DataArray) -> tuple[np.ndarray, str]:
        factor, unit = _DISPLAY.get(str(da.attrs.get("units", "1")), (1.0, str(da.attrs.get("units", "1"))))
        return np.asarray(da.values, dtype=float) * factor, unit

    (x, xu), (y, yu) = scaled(ds[names[0]]), scaled(ds[names[1]])
    mv, mu = scaled(ds[metric])
    fig, ax = plt.subplots(figsize=(7, 5.5))
    if ds.attrs["design"] == "grid":
        order = (names[1], names[0])
        v = value.transpose(*order).values
        mv = scaled(ds[metric].transpose(*order))[0]
        ax.pcolormesh(
            _edges(x, _log(x)), _edges(y, _log(y)), np.ma.masked_invalid(v), cmap="RdYlGn", vmin=0, vmax=1
        )
        for j, yy in enumerate(y):
            for i, xx in enumerate(x):
                text = f"{mv[j, i]:.3g}" if math.isfinite(mv[j, i]) else "-"
                ax.text(xx, yy, text, ha="center", va="center", fontsize=8)
    else:
        ax.scatter(x, y, c=value.values, cmap="RdYlGn", vmin=0, vmax=1, edgecolors="k")
        for xx, yy, m in zip(x, y, mv, strict=True):
            ax.annotate(f"{m:.3g}" if math.isfinite(m) else "-", (xx, yy), fontsize=7)
    if _log(x):
        ax.set_xscale("log")
    if _log(y):
        ax.set_yscale("log")
    ax.set_xlabel(f"{names[0]} [{xu}]")
    ax.set_ylabel(f"{names[1]} [{yu}]")
    ax.set_title(f"{ds.attrs['study_name']}: {what}\nnumbers: {metric} [{mu}] ('-': none)", fontsize=9)
    path = Path(path)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _log(c: np.ndarray) -> bool:
    """Values spread over more than a decade and a half: drawn on a log axis."""
    return bool(len(c) > 2 and np.all(c > 0) and c.max() / c.min() > 20)


def _edges(c: np.ndarray, log: bool = False) -> np.ndarray:
    """Cell edges around the centres ``c``: midpoints (geometric on a log axis), end cells symmetric."""
    c = np.log(np.asarray(c, dtype=float)) if log else np.asarray(c, dtype=float)
    if len(c) == 1:
        edges = c[0] + np.array([-0.5, 0.5]) * (abs(c[0]) * 0.2 or 1.0)
    else:
        mid = (c[1:] + c[:-1]) / 2
        edges = np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])
    return np.exp(edges) if log else edges


__all__ = ["plot_success_map"]
