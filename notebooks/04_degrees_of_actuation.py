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
# # 4 · Extra degrees of actuation: adduction and abduction (paper Fig. 4)
#
# A soft pneumatic finger has one actuated motion, flexion. The paper (§IV)
# adds sideways motion with an electromagnet at each fingertip: with both
# currents alike (N-S-N-S) the tips attract and the fingers close
# (**adduction**, Fig. 4b); with one current reversed (N-S-S-N) they repel and
# spread to a distance of 4.3 cm (**abduction**, Fig. 4c).
#
# This notebook runs the bundled co-simulation scenes `adduction` and
# `abduction` (`models/scenes/*.toml`: two finger FMUs, two coil FMUs and the
# magnetic block) with `cosim.run`, and plots the distance between the
# fingertips over time and the shapes of the fingers. The lateral stiffness of
# the fingers was calibrated on abduction (to the paper's 4.3 cm), so abduction
# reproduces a fit and adduction is a prediction.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) simulates short
# stretches; `full` (the default) runs the scenes' own stop times plus a longer
# Gauss-Seidel abduction run, and writes the figures as PNG files to
# `COSIM_FIGURES` (default `out/figures`).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import cosim
from cosim.config import scene as cosim_scene

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

# stop times [s]; None: the scene's own
STOP_TIME = {"adduction": 0.05, "abduction": 0.1} if QUICK else {"adduction": None, "abduction": None}
GAUSS_SEIDEL_STOP_TIME = 0.1 if QUICK else 2.5  # [s], the abduction run with Gauss-Seidel ordering
PAPER_ABDUCTION_DISTANCE = 4.3e-2  # [m], the paper's Fig. 4c


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")

# %% [markdown]
# ## The runs
#
# Each dataset holds `tip_distance` (the distance between the two fingertip
# elements), the positions of every joint node of both fingers
# (`index__node3_position`, ..., `index__tip_position`), `contact_time` (NaN if
# the tips never touch) and, in `attrs["outcome"]`, what the run finds. When a
# run ends without contact the outcome also reports the static equilibrium of
# the two-finger system and whether it is stable (`static_tip_distance`,
# `min_stiffness_eigenvalue`: the smallest eigenvalue of the static stiffness
# matrix; negative means unstable).

# %%
runs = {name: cosim.run(name, stop_time=STOP_TIME[name]) for name in ("adduction", "abduction")}
scenes = {name: cosim_scene.load(name) for name in runs}
for name, r in runs.items():
    td = r["tip_distance"].values
    print(f"{name}: status {r.attrs['status']}, {r['time'].values[-1]:.3f} s with {r.attrs['algorithm']}")
    print(f"    claim:   {r.attrs['claim']}")
    print(f"    outcome: {r.attrs['outcome']}")
    print(
        f"    tip distance {td[0] * 1e2:.2f} cm at the start, {td.min() * 1e2:.2f} to {td.max() * 1e2:.2f} cm "
        f"over the run, {td[-1] * 1e2:.2f} cm at the end"
    )

# %% [markdown]
# ## Tip distance against time
#
# The distance between the fingertip elements for both scenes; the paper's
# abduction distance (4.3 cm) dashed, the static equilibrium of the abduction
# scene dotted (if the run ended without contact), and the contact distance of
# the two coils (where adduction stops).
#
# **What to read from it:** in adduction the tips close until the coils touch;
# in abduction they overshoot and swing back towards the equilibrium, damped
# by the fingers' joint damping. Whether the abduction run has settled, and
# where, is printed below the figure.

# %%
fig, ax = plt.subplots(figsize=(8.5, 5), layout="constrained")
for k, (name, r) in enumerate(runs.items()):
    ax.plot(
        r["time"].values,
        r["tip_distance"].values * 1e2,
        color=f"C{k}",
        label=f"{name} ({r.attrs['algorithm']})",
    )
    ct = float(r["contact_time"])
    if np.isfinite(ct):
        ax.axvline(ct, color=f"C{k}", ls="--", lw=0.8, label=f"{name}: contact at {ct * 1e3:.1f} ms")
add, abd = runs["adduction"], runs["abduction"]
contact_distance = float(add["tip_distance"].values[0] - add["gap"].values[0])  # [m], distance at zero gap
ax.axhline(
    contact_distance * 1e2, color="grey", lw=0.8, label=f"coils touch: {contact_distance * 1e2:.2f} cm"
)
ax.axhline(PAPER_ABDUCTION_DISTANCE * 1e2, color="k", ls="--", lw=1, label="paper, abduction: 4.3 cm")
if "static_tip_distance" in abd:
    ax.axhline(
        float(abd["static_tip_distance"]) * 1e2,
        color="C1",
        ls=":",
        lw=1.2,
        label=f"abduction static equilibrium {float(abd['static_tip_distance']) * 1e2:.2f} cm",
    )
ax.set(xlabel="time [s]", ylabel="distance between the fingertips [cm]", title="fingertip distance")
ax.legend(fontsize=8)
save(fig, "04_tip_distance")

t_abd, td_abd = abd["time"].values, abd["tip_distance"].values
tail = t_abd >= 0.8 * t_abd[-1]
swing = float(np.ptp(td_abd[tail]))
if swing < 1e-3:
    print(
        f"abduction has settled: the last 20 % of the run stays within {swing * 1e3:.2f} mm, "
        f"at {td_abd[-1] * 1e2:.2f} cm (paper: {PAPER_ABDUCTION_DISTANCE * 1e2:.1f} cm, "
        f"difference {abs(td_abd[-1] - PAPER_ABDUCTION_DISTANCE) * 1e3:.2f} mm)"
    )
else:
    print(
        f"abduction has not settled in {t_abd[-1]:.2f} s: it still swings by {swing * 1e3:.1f} mm "
        "over the last 20 % of the run (quick mode runs are too short to settle)"
    )
ct_add = float(add["contact_time"])
print(
    "adduction: "
    + (
        f"the coils touch at {ct_add * 1e3:.1f} ms"
        if np.isfinite(ct_add)
        else f"no contact within {add['time'].values[-1]:.2f} s"
    )
)

# %% [markdown]
# ## Finger shapes (Fig. 4b, 4c)
#
# Top view of both fingers, from their bases through the joint nodes to the
# fingertip elements, at the start (dotted) and at the end (solid) of each run.
# The fingers flex (curl) in their vertical planes under pressure; the
# magnetic force bends them sideways, in $y$, which is the extra degree of
# actuation.


# %%
def finger_shape(ds, scene, finger, k):
    """Base, joint nodes and tip of ``finger`` at sample ``k`` [mm], shape (points, xyz)."""
    nodes = sorted(
        (
            str(v)
            for v in ds.data_vars
            if str(v).startswith(f"{finger}__node") and str(v).endswith("_position")
        ),
        key=lambda name: int(name.split("__node")[1].split("_")[0]),
    )
    base = np.asarray(scene.parts[finger]["base"])
    pts = [base] + [ds[n].values[k] for n in nodes] + [ds[f"{finger}__tip_position"].values[k]]
    return np.array(pts) * 1e3


fig, axes = plt.subplots(1, 2, figsize=(12, 5), layout="constrained", sharey=True)
for ax, (name, r) in zip(axes, runs.items(), strict=True):
    fingers = sorted(str(v).split("__")[0] for v in r.data_vars if str(v).endswith("__node1_position"))
    for c, finger in enumerate(fingers):
        for k, ls, when in ((0, ":", "start"), (-1, "-", "end")):
            shape = finger_shape(r, scenes[name], finger, k)
            ax.plot(
                shape[:, 0],
                shape[:, 1],
                ls,
                marker="o",
                ms=3,
                color=f"C{c + 2}",
                label=f"{finger}, {when} (t = {r['time'].values[k]:.2f} s)",
            )
    ax.set(
        xlabel="x [mm]",
        ylabel="y [mm]",
        title=f"{name}: tip distance {r['tip_distance'].values[0] * 1e2:.2f} → {r['tip_distance'].values[-1] * 1e2:.2f} cm",
    )
    ax.set_aspect("equal")
    ax.legend(fontsize=7.5)
save(fig, "04_finger_shapes")

# %% [markdown]
# ## Is the abduction equilibrium stable?
#
# The printed outcome above includes the static equilibrium of the repelling
# pair and the smallest eigenvalue of its static stiffness. A negative
# eigenvalue means the symmetric spread is a saddle: along at least one
# direction of the joints' motion the magnetic interaction softens the system
# more than the fingers' elastic stiffness stiffens it, so a small departure
# along that direction grows instead of dying out.
# The scene uses the Jacobi algorithm, which advances both fingers from the
# same instant and keeps the mirror symmetry exactly. Gauss-Seidel advances one
# finger first: a small asymmetry at every step. Running the same scene with
# Gauss-Seidel (`cosim.run("abduction", algorithm="gauss-seidel")`) over a
# longer time shows what happens to a real, never perfectly symmetric hand:
# the two curves agree while the asymmetry is small, then the Gauss-Seidel run
# leaves the equilibrium; after the first contact its motion is irregular (the
# tips may part and touch again), which the figure shows as it is.

# %%
gs = cosim.run("abduction", algorithm="gauss-seidel", stop_time=GAUSS_SEIDEL_STOP_TIME)
if "min_stiffness_eigenvalue" in abd:
    lam = float(abd["min_stiffness_eigenvalue"])
    print(
        f"abduction static equilibrium: tip distance {float(abd['static_tip_distance']) * 1e2:.2f} cm, "
        f"smallest stiffness eigenvalue {lam:.3g} N.m/rad -> {'stable' if lam > 0 else 'UNSTABLE'}"
    )
else:
    print("the abduction run ended in contact; no static equilibrium was computed")
ct_gs = float(gs["contact_time"])
print(
    f"Gauss-Seidel abduction ({gs['time'].values[-1]:.2f} s, status {gs.attrs['status']}): "
    + (
        f"the fingers roll off the equilibrium and the coils first touch at {ct_gs:.3f} s"
        if np.isfinite(ct_gs)
        else "no contact within the run"
    )
    + f"; at the end the tip distance is {gs['tip_distance'].values[-1] * 1e2:.2f} cm "
    f"(gap {gs['gap'].values[-1] * 1e3:.2f} mm)"
)

fig, ax = plt.subplots(figsize=(8.5, 4.8), layout="constrained")
ax.plot(abd["time"].values, abd["tip_distance"].values * 1e2, label="Jacobi (the scene's algorithm)")
ax.plot(gs["time"].values, gs["tip_distance"].values * 1e2, label="Gauss-Seidel")
if "static_tip_distance" in abd:
    ax.axhline(float(abd["static_tip_distance"]) * 1e2, color="k", ls=":", lw=1, label="static equilibrium")
ax.axhline(contact_distance * 1e2, color="grey", lw=0.8, label="coils touch")
ax.set(
    xlabel="time [s]",
    ylabel="distance between the fingertips [cm]",
    title="abduction: Jacobi against Gauss-Seidel ordering",
)
ax.legend(fontsize=8)
save(fig, "04_abduction_stability")

# %% [markdown]
# ## Conclusion
#
# The printed lines above give, for this run, whether adduction closes the tips
# (the paper's Fig. 4b claim, here a prediction of the calibrated model), where
# abduction settles against the paper's 4.3 cm (a fit, by calibration), and
# whether that equilibrium is stable. If the stiffness eigenvalue is negative
# and the Gauss-Seidel run leaves the equilibrium until the coils touch, the
# spread posture of Fig. 4c is
# reachable only under exact symmetry: the paper's own §V caution about
# unstable magnet configurations, made quantitative.
