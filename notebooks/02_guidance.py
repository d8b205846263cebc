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
# # 2 · Magnetic guidance of a fingertip onto a target (paper Fig. 2b)
#
# A pneumatic soft finger at 10 kPa carries an electromagnet at its tip; a
# permanent N52 magnet sits on a fixed target (a mug handle), offset from the
# fingertip by the paper's $r = [25, 10, 4]$ mm. When the coil is switched on,
# does the magnetic force pull the misplaced fingertip onto the target?
#
# This notebook runs the bundled co-simulation scene `guidance`
# (`models/scenes/guidance.toml`: a finger FMU and a coil FMU stepped by the
# master together with the magnetic-interaction block) with
# `cosim.run("guidance")`, and plots the fingertip trajectory with the magnetic
# force acting on it and the gap to the target over time.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) simulates a short
# stretch; `full` (the default) runs the scene's own stop time and writes the
# figures as PNG files to `COSIM_FIGURES` (default `out/figures`).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import colors

import cosim
from cosim.config import scene as cosim_scene
from cosim.core.events import crossing

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

STOP_TIME = 0.15 if QUICK else None  # [s]; None: the scene's own stop time


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")

# %% [markdown]
# ## The run
#
# The dataset holds the fingertip element's position (`tip_position`), the
# dipole force on it (`magnetic_force`), the gap to the target (`gap`: centre
# distance minus contact distance, zero at contact), the coil's current and
# temperature, the first contact time (`contact_time`, NaN if none) and every
# unit output (`finger__node3_position`, `target__position`, ...). The scene's
# claim and what the run finds are in `attrs`.

# %%
ds = cosim.run("guidance", stop_time=STOP_TIME)
SCENE = cosim_scene.load("guidance")
if ds.attrs["status"] != "ok":
    print("the run did not finish:", ds.attrs["message"])

t = ds["time"].values  # [s]
tip = ds["tip_position"].values * 1e3  # (time, xyz) [mm]
force = ds["magnetic_force"].values  # (time, xyz) [N]
fmag = np.linalg.norm(force, axis=1)  # [N]
gap = ds["gap"].values * 1e3  # [mm]
target = ds["target__position"].values[0] * 1e3  # [mm] (the target is fixed)
contact_time = float(ds["contact_time"])  # [s], NaN: no contact
contact = np.isfinite(contact_time)

print("claim:  ", ds.attrs["claim"])
print("outcome:", ds.attrs["outcome"])
print(
    f"simulated {t[-1]:.3f} s in {ds.attrs['macro_steps']} macro steps of {ds.attrs['macro_step'] * 1e3:g} ms"
)
print(f"initial gap {gap[0]:.2f} mm, final gap {gap[-1]:.3f} mm")
print(
    f"largest magnetic force {fmag.max():.2f} N at t = {t[np.argmax(fmag)] * 1e3:.1f} ms; "
    f"peak coil temperature rise {float(ds['peak_coil_temperature']) - ds['coil_temperature'].values[0]:.3f} K"
)

# %% [markdown]
# ## Trajectory and magnetic force
#
# Left: side view of the whole finger, its shape at the start (dotted) and at
# the end of the run (solid), from the base through the joint nodes to the
# fingertip element. Middle and right: top and side views close to the target,
# with the path of the fingertip element's centre (blue) and the target magnet
# (star). The dashed circle is the contact distance around the target's centre
# (half the coil core plus half the magnet): contact means the fingertip's
# centre reaches this circle, not the star. The arrows along the path show the
# direction of the magnetic force on the fingertip at evenly spaced times up to
# contact (all of equal length in 3-D, so a short arrow points out of the
# drawing plane); their colour is the force magnitude on a log scale.
#
# **What to read from it:** the force points at the target throughout the
# approach and grows by orders of magnitude as the gap closes (dipole force
# $\propto 1/r^4$); the finger bends sideways and downwards out of its
# pressure-driven curl so that the fingertip ends on the target.

# %%
fingers = [str(v).split("__")[0] for v in ds.data_vars if str(v).endswith("__node1_position")]


def finger_shape(ds, finger, k):
    """Base, joint nodes and tip of ``finger`` at sample ``k`` [mm], shape (points, xyz)."""
    nodes = sorted(
        (
            str(v)
            for v in ds.data_vars
            if str(v).startswith(f"{finger}__node") and str(v).endswith("_position")
        ),
        key=lambda name: int(name.split("__node")[1].split("_")[0]),
    )
    base = np.asarray(SCENE.parts[finger]["base"])
    pts = [base] + [ds[n].values[k] for n in nodes] + [ds[f"{finger}__tip_position"].values[k]]
    return np.array(pts) * 1e3


end = crossing(t, gap).index if contact else len(t) - 1  # arrows up to contact (first sample in contact)
on = np.flatnonzero(fmag[: end + 1] > 0)  # the force is zero at t = 0 (the current starts at 0)
arrows = np.unique(on[np.linspace(0, len(on) - 1, 14).astype(int)])
direction = force[arrows] / fmag[arrows][:, None]
norm = colors.LogNorm(vmin=fmag[arrows].min(), vmax=fmag[arrows].max())
# contact distance: centre distance minus gap
d_c = float(ds["magnetics__distance_coil_target"].values[0] - ds["gap"].values[0]) * 1e3  # [mm]
box_lo = np.minimum(tip.min(axis=0), target - d_c)
box_hi = np.maximum(tip.max(axis=0), target + d_c)
margin = 0.15 * (box_hi - box_lo).max()
length = 0.08 * (box_hi - box_lo).max()  # arrow length [mm]

fig, axes = plt.subplots(1, 3, figsize=(15, 5), layout="constrained", width_ratios=[0.8, 1, 1])
views = (
    ((0, 2), "side view, whole finger", False),
    ((0, 1), "top view, near the target", True),
    ((0, 2), "side view, near the target", True),
)
for ax, ((a, b), title, zoom) in zip(axes, views, strict=True):
    for finger in fingers:
        for k, ls, lab in ((0, ":", "finger at start"), (-1, "-", "finger at end")):
            shape = finger_shape(ds, finger, k)
            ax.plot(shape[:, a], shape[:, b], ls, color="0.45", marker="o", ms=3, label=lab)
    ax.plot(tip[:, a], tip[:, b], color="C0", lw=1.5, label="fingertip path")
    ax.plot(tip[0, a], tip[0, b], "o", color="C0", label="fingertip at start")
    ax.plot(target[a], target[b], "*", color="purple", ms=16, label="target magnet")
    ax.add_patch(
        plt.Circle(
            (target[a], target[b]),
            d_c,
            fill=False,
            ls="--",
            color="purple",
            lw=0.8,
            label=f"contact distance {d_c:.1f} mm",
        )
    )
    if zoom:
        q = ax.quiver(
            tip[arrows, a],
            tip[arrows, b],
            length * direction[:, a],
            length * direction[:, b],
            fmag[arrows],
            norm=norm,
            cmap="plasma",
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.007,
        )
        ax.set_xlim(box_lo[a] - margin, box_hi[a] + margin)
        ax.set_ylim(box_lo[b] - margin, box_hi[b] + margin)
    ax.set(xlabel=f"{'xyz'[a]} [mm]", ylabel=f"{'xyz'[b]} [mm]", title=title)
    ax.set_aspect("equal")
handles, labels = axes[0].get_legend_handles_labels()
fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
fig.colorbar(q, ax=axes[1:], label="magnetic force on the fingertip |F| [N]", shrink=0.8)
save(fig, "02_guidance_trajectory")

# %% [markdown]
# ## Gap and force against time (Fig. 2b)
#
# Top: the gap between fingertip element and target, with the contact time
# (dashed) if contact happens. Bottom: the magnitude of the magnetic force on a
# log scale. After contact the gap stays slightly negative: the contact is a
# stiff penalty spring, so the small negative gap is its penetration (normal
# force divided by contact stiffness), not the magnets passing through each
# other.

# %%
fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, layout="constrained")
axes[0].plot(t * 1e3, gap, color="C0")
axes[0].axhline(0, color="grey", lw=0.7)
axes[1].semilogy(t * 1e3, fmag, color="C3")  # log axis: the zero at t = 0 is not drawn
if contact:
    for ax in axes:
        ax.axvline(
            contact_time * 1e3, color="k", ls="--", lw=0.9, label=f"contact at {contact_time * 1e3:.1f} ms"
        )
    axes[0].legend(fontsize=8)
axes[0].set(ylabel="gap to the target [mm]", title="fingertip gap to the target")
axes[1].set(xlabel="time [ms]", ylabel="|magnetic force| [N]", title="magnetic force on the fingertip")
save(fig, "02_guidance_gap")

if contact:
    after = t >= contact_time
    print(
        f"contact at {contact_time * 1e3:.1f} ms; afterwards the gap stays within "
        f"[{gap[after].min():.3f}, {gap[after].max():.3f}] mm"
    )
else:
    print(f"no contact within {t[-1]:.3f} s; the smallest gap was {gap.min():.2f} mm")

# %% [markdown]
# ## Conclusion
#
# The printed lines above say whether and when the fingertip reaches the target
# and whether it stays there. If contact is reported and the gap afterwards
# stays within a fraction of a millimetre of zero, the paper's claim (the
# fingertip is pulled onto the target) holds for these parameters.
#
# Two caveats belong with this figure (README, "The pipeline, on the guidance
# scene"): the paper gives no frame for its offset, and the scene takes it in
# world coordinates with the finger pointing along −x; and the largest force
# printed above occurs when the magnets are a few millimetres apart, where the
# point-dipole model is outside its validity, so the force near contact is an
# estimate, not a prediction.
