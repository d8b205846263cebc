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
# # 8 · Shaping the hand: three fingers, one supply, and what decides the answer
#
# The paper's hand is the RBO Hand 2. Its §IV-V proposes magnets that shape the
# hand before a grasp: chosen fingers adduct, others abduct. The bundled scene
# `hand_shaping` (`models/scenes/hand_shaping.toml`) has three fingers (index,
# middle, ring) 2.8 cm apart on one 10 kPa pressure line. Each carries the
# paper's coil at node 8, and one 10.25 V supply drives all three. The ring coil
# is wired reversed, so index and middle attract and middle and ring repel.
#
# The notebook runs the scene three times with `cosim.run`: as it is, with the
# ring coil unpowered (what the reversed coil adds), and with every coil on the
# soft-iron core law (docs/physics.md, "Core laws"). It also plots the two core
# laws' moments against the current: that modelling choice decides the forces.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) simulates 40 ms;
# `full` (the default) runs the scene's 0.5 s and writes the figures as PNG files
# to `COSIM_FIGURES` (default `out/figures`).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from cosim_models.magnetics import coil_moment

import cosim
from cosim.config import params

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))
STOP_TIME = 0.04 if QUICK else None  # [s]; None: the scene's own stop time
COILS = ("coil_index", "coil_middle", "coil_ring")


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")

# %% [markdown]
# ## Three runs of the scene
#
# The same scene each time, changed only by `overrides`: the ring coil at 0 V,
# or `core_law = "soft_iron"` on every coil. Every run's dataset carries every
# unit output; the tip positions give the pairwise tip distances.

# %%
runs = {
    "as wired (ring reversed)": cosim.run("hand_shaping", stop_time=STOP_TIME),
    "ring coil off": cosim.run(
        "hand_shaping", overrides={"parts.coil_ring.voltage": "0 V"}, stop_time=STOP_TIME
    ),
    "soft-iron core law": cosim.run(
        "hand_shaping", overrides={f"parts.{c}.core_law": "soft_iron" for c in COILS}, stop_time=STOP_TIME
    ),
}


def distance(ds, a, b):
    """Tip distance [m] of fingers ``a`` and ``b`` against time."""
    return np.linalg.norm(ds[f"{a}__tip_position"].values - ds[f"{b}__tip_position"].values, axis=1)


for label, ds in runs.items():
    ct = float(ds["contact_time"])
    im, mr = distance(ds, "index", "middle"), distance(ds, "middle", "ring")
    contact = f"{ct * 1e3:.1f} ms" if np.isfinite(ct) else "none"
    print(
        f"{label:26s} index-middle contact {contact:>8s}; middle-ring {mr[0] * 1e2:.2f} -> {mr[-1] * 1e2:.2f} cm "
        f"(peak {mr.max() * 1e2:.2f} cm); index-middle at the end {im[-1] * 1e2:.2f} cm"
    )

# %% [markdown]
# ## Tip distances against time
#
# Left: index and middle, which the magnets pull together (the dashed line is the
# contact distance of the two coils' contact spheres, 2 cm). Right: middle and
# ring, which the reversed ring coil pushes apart.
#
# **What to read from it:** with the paper's core law the pair closes within
# about 16 ms. The reversed ring coil spreads middle and ring well beyond what
# the ring reaches when it is unpowered and only falls behind the adducting
# middle finger. With the soft-iron core the forces between two coils are about 14 times weaker
# (the moments are a quarter), so the same wiring shapes the hand far more slowly.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained", sharex=True)
for k, (label, ds) in enumerate(runs.items()):
    t = ds["time"].values * 1e3
    axes[0].plot(t, distance(ds, "index", "middle") * 1e2, color=f"C{k}", label=label)
    axes[1].plot(t, distance(ds, "middle", "ring") * 1e2, color=f"C{k}", label=label)
axes[0].axhline(2.0, color="0.5", ls="--", lw=1, label="contact distance (spheres)")
axes[0].set_title("index - middle (adduction)")
axes[1].set_title("middle - ring (abduction)")
for ax in axes:
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("tip distance [cm]")
    ax.legend(fontsize=8)
save(fig, "08_hand_tip_distances")

# %% [markdown]
# ## The two core laws
#
# The coil's moment against its current under the paper's core law
# ($N i S + M_r V \tanh(i/i_\text{ref})$, the core at its remanence from a few
# tens of milliamperes on) and the soft-iron law ($N i S + M_s V \tanh(i/i_s)$:
# induced by the winding's field, limited by the core's demagnetising factor,
# saturating at $J_s$ = 2 T). The vertical line is the scenes' 0.41 A.
#
# **What to read from it:** at 0.41 A the soft-iron coil has 0.29 A·m² against
# 1.10 A·m², and at 50 mA it has about 23 times less. Every force between two
# coils scales with the product of their moments.

# %%
values = params.load("paper_coil", "coil").values
current = np.linspace(0.0, 1.0, 201)  # [A]
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for law, name in (("paper", "paper's core law"), ("soft_iron", "soft-iron core law")):
    ax.plot(current, [coil_moment(i, values, law) for i in current], label=name)
ax.axvline(0.41, color="0.5", ls=":", label="0.41 A (the scenes)")
ax.set_xlabel("coil current [A]")
ax.set_ylabel("moment [A·m²]")
ax.legend()
save(fig, "08_core_laws")
