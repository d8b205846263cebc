# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 1 · Sequential magnetic funnels (paper Fig. 1)
#
# A free permanent magnet released near a fixed one does not jump straight onto it:
# the paper (§II-B, eq. 1) describes its motion as a sequence of *funnels*. From
# its position $p_t$ the magnet moves to the point of lowest potential energy in
# a small neighbourhood $I(p_t)$ around it,
# $p_{t+1} = \arg\min_{p \in I(p_t)} U(p)$, with $U = -m_\text{free} \cdot B_\text{fixed}$,
# and the sequence stops when $p_t$ itself is the lowest point of its
# neighbourhood.
#
# This notebook runs the bundled analysis scene `funnel`
# (`models/scenes/funnel.toml`: two N52 Ø10 × 5 mm magnets) with
# `cosim.run("funnel")` and plots what it returns. No co-simulation is involved:
# the scene is an analysis, evaluated in a fraction of a second.
#
# **Run size.** The next cell reads `COSIM_NOTEBOOK_MODE`: `quick` (used by the
# tests) evaluates the energy on a coarse neighbourhood; `full` (the default)
# uses the scene's own neighbourhood and writes the figures as PNG files to
# `COSIM_FIGURES` (default `out/figures`).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import colors

import cosim
from cosim.config import scene as cosim_scene

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

# quick: 3 rings x 12 directions per neighbourhood; full: the scene's own grid
GRID = {"analysis.rings": 3, "analysis.directions": 12} if QUICK else {}


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")

# %% [markdown]
# ## The funnel sequence
#
# `cosim.run` returns an `xarray.Dataset`: the positions $p_t$
# (`funnel_position`), their energies (`funnel_energy`), for every step the
# neighbourhood points (`map_points`) and the energy on them (`energy_map`), and
# the contact distance of the two magnets (points closer than that are projected
# onto the contact sphere: the magnets cannot interpenetrate). The free magnet is
# `aligned` with the local field (it turns into the field as it moves). The
# scene's claim and what the computation finds are in `attrs`.

# %%
SCENE = cosim_scene.load("funnel", GRID)
ds = cosim.run("funnel", overrides=GRID)

plane = SCENE.analysis["plane"]  # the plane of the neighbourhoods, e.g. "xz"
i, j = "xyz".index(plane[0]), "xyz".index(plane[1])
pos = ds["funnel_position"].values * 1e3  # (step, xyz) [mm]
energy = ds["funnel_energy"].values  # (step,) [J]
pts = ds["map_points"].values * 1e3  # (map_step, candidate, xyz) [mm]
emap = ds["energy_map"].values  # (map_step, candidate) [J]
d_c = float(ds["contact_distance"]) * 1e3  # [mm]
radius = SCENE.analysis["radius"] * 1e3  # [mm]
step_lengths = np.linalg.norm(np.diff(pos, axis=0), axis=1)  # [mm]
distance = np.linalg.norm(pos, axis=1)  # from the fixed magnet [mm]

print("claim:  ", ds.attrs["claim"])
print("outcome:", ds.attrs["outcome"])
print(f"start: {np.round(pos[0], 2)} mm, {distance[0]:.2f} mm from the fixed magnet")
print(f"{len(step_lengths)} steps; longest {step_lengths.max():.3f} mm (neighbourhood radius {radius:g} mm)")
print(f"{pts.shape[1]} points per neighbourhood")

# %% [markdown]
# ## Energy maps of the neighbourhoods
#
# Each disc of coloured points is one neighbourhood $I(p_t)$, coloured by the
# free magnet's potential energy $U$ (symmetric-log colour scale: $U$ varies by
# orders of magnitude between the start and the contact). The red line is the
# sequence $p_t$; the dashed circle is the contact distance around the fixed
# magnet (star). Where a disc reaches inside the circle its points lie on the
# circle (projected).
#
# **What to read from it:** every step goes to the darkest (lowest-energy)
# point of its disc, so the sequence slides down the energy landscape towards
# the fixed magnet; the last neighbourhood touches the contact circle.

# %%
fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
u = emap.ravel()
norm = colors.SymLogNorm(linthresh=float(np.min(np.abs(u[u != 0]))), vmin=u.min(), vmax=u.max())
for k in range(pts.shape[0]):
    points = ax.scatter(pts[k, :, i], pts[k, :, j], c=emap[k], s=5, cmap="viridis", norm=norm)
ax.plot(pos[:, i], pos[:, j], "r.-", lw=1.2, ms=7, label="funnel sequence $p_t$")
ax.plot(pos[0, i], pos[0, j], "o", mfc="none", mec="r", ms=11, label="start $p_0$")
ax.plot(0, 0, "*", color="purple", ms=15, label="fixed magnet")
ax.add_patch(plt.Circle((0, 0), d_c, fill=False, ls="--", color="grey", label="contact distance"))
ax.set(
    xlabel=f"{plane[0]} [mm]",
    ylabel=f"{plane[1]} [mm]",
    title="potential energy on each neighbourhood $I(p_t)$",
)
ax.set_aspect("equal")
ax.legend(fontsize=8, loc="best")
fig.colorbar(points, ax=ax, label="potential energy U [J]")
save(fig, "01_funnel_maps")

# %% [markdown]
# ## Three neighbourhoods up close
#
# The first, a middle and the last neighbourhood, each drawn around its own
# centre $p_t$ (the black dot) and coloured by the energy relative to the
# centre, $U - U(p_t)$. The red cross is the neighbourhood's minimum, the next
# position $p_{t+1}$. In the last panel the minimum is the centre itself (or, if
# the scene's `max_steps` ran out first, the text below says so): this is where
# the sequence stops.

# %%
shown = sorted({0, pts.shape[0] // 2, pts.shape[0] - 1})
fig, axes = plt.subplots(1, len(shown), figsize=(5.2 * len(shown), 4.4), layout="constrained")
for ax, k in zip(np.atleast_1d(axes), shown, strict=True):
    local = pts[k] - pos[k]
    rel = emap[k] - emap[k, 0]  # candidate 0 is p_t itself
    m = ax.scatter(local[:, i], local[:, j], c=rel, s=14, cmap="viridis")
    best = int(np.argmin(emap[k]))
    ax.plot(0, 0, "k.", ms=10)
    ax.plot(local[best, i], local[best, j], "x", color="red", ms=13, mew=3, label="minimum: $p_{t+1}$")
    ax.set(
        xlabel=f"{plane[0]} − {plane[0]}$_t$ [mm]",
        ylabel=f"{plane[1]} − {plane[1]}$_t$ [mm]",
        title=f"step t = {k}: |p_t| = {distance[k]:.2f} mm",
    )
    ax.set_aspect("equal")
    ax.legend(fontsize=8, loc="upper right")
    fig.colorbar(m, ax=ax, label="U − U(p_t) [J]")
save(fig, "01_funnel_neighbourhoods")
last_best = int(np.argmin(emap[-1]))
print(
    "last neighbourhood: "
    + (
        "its minimum is its centre, the sequence stops there"
        if last_best == 0
        else "its minimum is NOT its centre"
    )
)

# %% [markdown]
# ## Energy and distance along the sequence, and a magnet that cannot turn
#
# For comparison the same scene is run with a free magnet that keeps its axis
# along $z$ (`free_orientation = "fixed"`, an override of the scene). Left: the
# energy $U(p_t)$ at each step (symmetric-log scale). Right: the distance of
# $p_t$ from the fixed magnet with the contact distance dashed.
#
# **What to read from it:** in both cases the energy only falls (each step
# picks the lowest point of a neighbourhood that contains the current point)
# and the sequence ends where the distance meets the contact distance, i.e. the
# funnels lead the free magnet onto the fixed one. The printed checks below say
# whether this holds for the numbers computed here.

# %%
fixed_axis = cosim.run(
    "funnel", overrides={**GRID, "analysis.free_orientation": "fixed", "analysis.free_axis": "[0, 0, 1] 1"}
)
runs = {"aligned with the field": ds, "axis fixed along z": fixed_axis}
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
for label, r in runs.items():
    p = r["funnel_position"].values * 1e3
    axes[0].plot(r["step"].values, r["funnel_energy"].values, "o-", ms=4, label=label)
    axes[1].plot(r["step"].values, np.linalg.norm(p, axis=1), "o-", ms=4, label=label)
e_all = np.concatenate([r["funnel_energy"].values for r in runs.values()])
axes[0].set_yscale("symlog", linthresh=float(np.min(np.abs(e_all[e_all != 0]))))
axes[0].set(xlabel="funnel step t [1]", ylabel="U(p_t) [J]", title="energy along the sequence")
axes[1].axhline(d_c, color="grey", ls="--", label=f"contact distance {d_c:.1f} mm")
axes[1].set(xlabel="funnel step t [1]", ylabel="|p_t|, distance from the fixed magnet [mm]", title="approach")
for ax in axes:
    ax.legend(fontsize=8)
save(fig, "01_funnel_sequence")

for label, r in runs.items():
    e = r["funnel_energy"].values
    final, dc = float(r["final_distance"]), float(r["contact_distance"])
    monotone = bool(np.all(np.diff(e) <= 0))
    at_contact = abs(final - dc) < 1e-3 * dc
    print(
        f"{label}: {len(e) - 1} steps; energy {'falls monotonically' if monotone else 'does NOT fall monotonically'}; "
        f"ends {final * 1e3:.3f} mm from the fixed magnet "
        f"({'at' if at_contact else 'NOT at'} the contact distance {dc * 1e3:.3f} mm)"
    )

# %% [markdown]
# ## Conclusion
#
# The paper's claim is that sequential funnels lead the free magnet to the
# fixed one. The lines printed above state, for the numbers computed in this
# run, whether the energy fell at every step and whether the sequence ended at
# the contact distance; if both hold for both orientations, the claim is
# reproduced, and a free magnet that can turn into the field needs a different
# number of steps from one whose axis is held, but ends at the same place.
