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
# # 3 · Non-contact manipulation: does the plate rise from 6 cm? (paper Fig. 3b)
#
# The paper (§III-B) lifts a thin, light plate carrying an N52 magnet off a
# table with the electromagnet in the palm, from a gap of 6 cm. Whether this can
# work is a force balance: the magnetic pull on the plate must exceed its weight
# $m g$. The paper computes the pull with a U-core law,
# $F = \mu_0 N^2 i^2 A_g / (4 l_g^2)$; the alternative is the dipole-dipole
# force between the coil and the plate's magnet.
#
# This notebook runs the bundled co-simulation scene `noncontact`
# (`models/scenes/noncontact.toml`: a coil FMU fixed in the palm, a plate FMU on
# a table, the magnetic block) with `cosim.run("noncontact")` for both force
# laws, plots the pull against the weight over the gap with the largest gap at
# which the plate still lifts, the plate's trajectory from the paper's 6 cm, and
# runs started below that threshold.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) simulates a short
# stretch; `full` (the default) runs the scene's own stop time and writes the
# figures as PNG files to `COSIM_FIGURES` (default `out/figures`).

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

STOP_TIME = 0.06 if QUICK else None  # [s]; None: the scene's own stop time
LAWS = ("ucore", "dipole")
LAW_NAMES = {"ucore": "U-core law", "dipole": "dipole law"}


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")

# %% [markdown]
# ## The scene as the paper states it: 6 cm gap, both force laws
#
# The scene's own law is the paper's U-core law; the dipole law is the same
# scene with one override (`parts.magnetics.law = "dipole"`). Besides the time
# series (`plate_height`, `magnetic_force`, `gap`, ...), a `noncontact` dataset
# carries the pull curves of both laws at the steady current $V/R(T_\text{amb})$
# on a gap grid (`pull_force` over `gap_grid`), the plate weight
# (`plate_weight`), and per law the largest gap at which the pull still exceeds
# the weight (`lift_threshold_gap`, a bracketed root solve, not a sweep). Its
# `attrs["outcome"]` sets the paper's claim against what the run finds.

# %%
paper = {
    law: cosim.run("noncontact", overrides={"parts.magnetics.law": law}, stop_time=STOP_TIME) for law in LAWS
}
ds = paper["ucore"]
weight = float(ds["plate_weight"])  # [N]
threshold = {
    str(law): float(v) for law, v in zip(ds["law"].values, ds["lift_threshold_gap"].values, strict=True)
}
# the scene's initial gap, coil pole face to magnet top [m]
paper_gap = cosim_scene.load("noncontact").parts["plate"]["gap"]

print("claim:  ", ds.attrs["claim"])
print("outcome (U-core run):")
print("   " + ds.attrs["outcome"].replace("\n", "\n   "))
print(f"operating current {float(ds['operating_current']):.3f} A, plate weight {weight * 1e3:.1f} mN")
for law, r in paper.items():
    pull = float(r["magnetic_force"].values[-1, 2])  # the simulated pull at the end of the run [N]
    print(
        f"{LAW_NAMES[law]}: simulated pull at the end of the run {pull * 1e3:.2f} mN "
        f"= {pull / weight:.2%} of the weight; lift: {bool(r['lift'])}; "
        f"largest lifting gap {threshold[law] * 1e3:.2f} mm"
    )

# %% [markdown]
# ## Pull against weight over the gap
#
# The pull of each law at the steady current (lines, log-log) against the
# plate's weight (dashed). Each law lifts the plate at gaps left of the point
# where its line crosses the weight: the dotted verticals are the root-solved
# thresholds. The grey vertical is the paper's initial gap; the markers on it
# are the pull the co-simulation itself computed there (the last sample of each
# 6 cm run), a check that the simulated force and the tabulated law agree.
#
# **What to read from it:** at the paper's gap both lines lie far below the
# weight: the printed ratios above say by how much. The U-core law falls off as
# $1/l_g^2$ but starts from a pole area of only 1 cm², the dipole force as
# $1/r^4$; both cross the weight at a few millimetres to a couple of
# centimetres, not at 6 cm.

# %%
fig, ax = plt.subplots(figsize=(8, 5.5), layout="constrained")
gaps = ds["gap_grid"].values * 1e3  # [mm]
for k, law in enumerate(ds["law"].values):
    law = str(law)
    ax.loglog(
        gaps, ds["pull_force"].values[k], color=f"C{k}", label=f"{LAW_NAMES[law]}: pull at the steady current"
    )
    if np.isfinite(threshold[law]):
        ax.axvline(
            threshold[law] * 1e3,
            color=f"C{k}",
            ls=":",
            lw=1.2,
            label=f"{LAW_NAMES[law]}: lifts up to {threshold[law] * 1e3:.2f} mm",
        )
    ax.plot(
        paper_gap * 1e3,
        float(paper[law]["magnetic_force"].values[-1, 2]),
        "o",
        color=f"C{k}",
        mfc="none",
        ms=9,
        label=f"{LAW_NAMES[law]}: co-simulated pull at {paper_gap * 1e2:g} cm",
    )
ax.axhline(weight, color="k", ls="--", lw=1, label=f"plate weight m g = {weight * 1e3:.0f} mN")
ax.axvline(paper_gap * 1e3, color="grey", lw=1.5, label=f"paper's initial gap {paper_gap * 1e2:g} cm")
ax.set(
    xlabel="gap, coil pole face to magnet top [mm]",
    ylabel="magnetic pull on the plate [N]",
    title="pull against weight",
)
ax.legend(fontsize=7.5, loc="lower left")
save(fig, "03_noncontact_force_vs_weight")

# %% [markdown]
# ## Runs started below the threshold
#
# To see the plate lift, each law is run again from 80 % of its own threshold
# gap (`overrides={"parts.plate.gap": ...}`). Once the plate reaches the coil it
# rests on a stiff penalty contact (10⁵ N/m on 25 g: an oscillation period of
# about 3 ms). The scene's macro step of 0.5 ms resolves that period with only
# a few steps, so these runs use a macro step of 0.1 ms
# (`cosim.run(..., step=1e-4)`) and are checked against a run at 0.05 ms; the
# cell also reports what the scene's own step does with the same start.
#
# **What to read from it:** the plate lifts from inside each threshold. The
# approach and the resting height agree between the two steps; the bounces
# after the impact on the stiff contact are sensitive to the step (they differ
# by the amount printed), so the figure's bounces are illustrative, the time of
# impact and the final height are the results.

# %%
LIFT_STEP, CHECK_STEP = 1e-4, 5e-5  # [s]
lift, lift_check, lift_scene_step, start = {}, {}, {}, {}
for law in LAWS:
    if not np.isfinite(threshold[law]):
        print(f"{LAW_NAMES[law]}: no lifting gap at all, nothing to run")
        continue
    start[law] = 0.8 * threshold[law]
    overrides = {"parts.plate.gap": f"{start[law]!r} m", "parts.magnetics.law": law}
    lift[law] = cosim.run("noncontact", overrides=overrides, stop_time=STOP_TIME, step=LIFT_STEP)
    lift_check[law] = cosim.run("noncontact", overrides=overrides, stop_time=STOP_TIME, step=CHECK_STEP)
    lift_scene_step[law] = cosim.run("noncontact", overrides=overrides, stop_time=STOP_TIME)
    r, c, s = lift[law], lift_check[law], lift_scene_step[law]
    h, hs = r["plate_height"].values, s["plate_height"].values
    hc_on = c["plate_height"].interp(time=r["time"]).values  # the check run on this run's times
    ct = float(r["contact_time"])
    diff = np.abs(hc_on - h)  # [m]
    approach = r["time"].values < min(ct, float(c["contact_time"]))  # before either run touches the coil
    print(
        f"{LAW_NAMES[law]} from {start[law] * 1e3:.2f} mm: status {r.attrs['status']}, lift: {bool(r['lift'])}, "
        + (f"reaches the coil at {ct * 1e3:.1f} ms" if np.isfinite(ct) else "does not reach the coil")
        + f"; final height {h[-1] * 1e3:.3f} mm"
    )
    print(
        f"    against step {CHECK_STEP * 1e3:g} ms: contact time differs by "
        f"{abs(float(c['contact_time']) - ct) * 1e6:.3g} µs; height differs by up to "
        f"{float(np.max(diff[approach], initial=0.0)) * 1e3:.3g} mm during the approach, "
        f"{float(np.max(diff[~approach], initial=0.0)) * 1e3:.3g} mm after impact, "
        f"{float(diff[-1]) * 1e3:.2g} mm at the end"
    )
    over = hs.max() - start[law]  # how far above the pole face the plate got at the scene's step
    print(
        f"    scene step {s.attrs['macro_step'] * 1e3:g} ms: highest plate height {hs.max() * 1e3:.3f} mm, "
        f"final {hs[-1] * 1e3:.3f} mm"
        + (
            ": the plate passes the pole face, the coupling at this step is unstable for the contact"
            if over > 1e-3
            else ""
        )
    )

# %% [markdown]
# ## The plate's trajectory (Fig. 3b)
#
# Height of the plate above the table over time, for the paper's 6 cm start
# (both laws, solid) and for the starts below the thresholds (dashed, 0.1 ms
# step); the dotted lines mark the height at which each of those plates
# reaches the coil's pole face (its initial gap).
#
# **What to read from it:** from 6 cm the plate does not move (it sits on the
# table, pressed a few micrometres into it by its weight); from inside the
# threshold it rises within tens of milliseconds and stays at the coil.

# %%
fig, ax = plt.subplots(figsize=(8.5, 5), layout="constrained")
for k, law in enumerate(LAWS):
    r = paper[law]
    ax.plot(
        r["time"].values * 1e3,
        r["plate_height"].values * 1e3,
        color=f"C{k}",
        label=f"{LAW_NAMES[law]}, from {paper_gap * 1e3:.0f} mm: lift {bool(r['lift'])}",
    )
    if law in lift:
        r = lift[law]
        ax.plot(
            r["time"].values * 1e3,
            r["plate_height"].values * 1e3,
            "--",
            color=f"C{k}",
            label=f"{LAW_NAMES[law]}, from {start[law] * 1e3:.2f} mm: lift {bool(r['lift'])}",
        )
        ax.axhline(start[law] * 1e3, color=f"C{k}", ls=":", lw=0.8)
ax.set(xlabel="time [ms]", ylabel="plate height above the table [mm]", title="plate trajectory")
ax.legend(fontsize=8)
save(fig, "03_noncontact_plate_height")

# %% [markdown]
# ## Conclusion
#
# The paper's claim, that the plate rises to the hand from 6 cm, is tested by
# the force balance and by the co-simulation; the cell below states the verdict
# from the numbers of this run.

# %%
lifts_from_paper_gap = {law: bool(paper[law]["lift"]) for law in LAWS}
if not any(lifts_from_paper_gap.values()):
    print(
        f"With the paper's parameters the plate does not rise from {paper_gap * 1e2:g} cm under either law: "
        + ", ".join(f"the {LAW_NAMES[law]} lifts only up to {threshold[law] * 1e3:.2f} mm" for law in LAWS)
        + ". The claim does not hold with these numbers."
    )
else:
    print(
        "The plate rises from the paper's gap under: "
        + ", ".join(LAW_NAMES[law] for law, v in lifts_from_paper_gap.items() if v)
    )
below = [law for law in lift if bool(lift[law]["lift"])]
print(
    "Started below its threshold, the plate lifts under: "
    + (", ".join(LAW_NAMES[law] for law in below) or "none")
)
