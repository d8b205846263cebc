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
# `hand_shaping` (`models/scenes/hand_shaping.toml`) takes three fingers (index,
# middle, ring) of the `hand` part (`models/parameters/rbo_hand.toml`), 2.8 cm
# apart on one 10 kPa pressure line; the hand names them `hand_index`,
# `hand_middle` and `hand_ring`. Each carries the
# paper's coil at node 8, and one 10.25 V supply drives all three. The ring coil
# is wired reversed, so index and middle attract and middle and ring repel.
#
# The notebook runs the scene three times with `cosim.run`: as it is, with the
# ring coil unpowered (what the reversed coil adds), and with every coil on the
# soft-iron core law (docs/physics.md, "Core laws"). It also plots the two core
# laws' moments against the current: that modelling choice decides the forces.
#
# The last part is the paper's §VI proposal: magnets away from the main
# contacts stabilise a multi-contact grasp. `hand_stabilisation` holds a ball
# with three fingertips, with and without a pair of extra magnets (one in the
# palm, one in the ball), and bisects the largest force pulse the grasp survives.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) simulates 40 ms of the
# shaping scene and a shortened stabilisation scene with a coarse bisection;
# `full` (the default) runs the scenes' own durations, bisects to 0.02 N, and
# writes the figures as PNG files to `COSIM_FIGURES` (default `out/figures`).

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from cosim_models.magnetics import coil_moment

import cosim
from cosim.analysis import grasp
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
    return np.linalg.norm(ds[f"hand_{a}__tip_position"].values - ds[f"hand_{b}__tip_position"].values, axis=1)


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

# %% [markdown]
# ## Stabilising a grasp with extra magnets
#
# `hand_stabilisation` (`models/scenes/hand_stabilisation.toml`): the hand's
# index, ring and opposed thumb at 25 kPa cradle an 80 mm, 30 g ball under the
# palm. The `held_object` part is a free sphere with a normal penalty, damping
# and regularised Coulomb friction (μ = 0.8) at each fingertip and at the palm
# (docs/physics.md, "Held object"). The extra magnets are two of the paper's
# N52 cylinders, one in the palm and one 10 mm under the ball's top. "Without
# magnets" sets the palm magnet's remanence to 0 T and keeps everything else.
# A 20 ms downward pulse at 0.3 s pulls on the ball; the grasp survives when the
# ball ends within 5 mm of its held pose, touching the hand.
#
# First the ball's displacement from its held pose under one pulse, then the
# bisection of the largest pulse, for two survival criteria: "keeps its pose"
# (5 mm) and "not dropped" (40 mm, the ball's radius).

# %%
SHORT = {"scene.stop_time": "0.2 s", "parts.ball.pulse_start": "0.1 s"} if QUICK else {}
NO_MAGNETS = {"parts.palm_magnet.params.remanence": "0 T"}
CASES = {"with magnets": {}, "without magnets": NO_MAGNETS}
PULSE = "1.5 N"
COILS_OFF = {"parts.coil_index.voltage": "0 V", "parts.coil_ring.voltage": "0 V"}
RUNS = {
    "with magnets": ("hand_stabilisation", {}),
    "without magnets": ("hand_stabilisation", NO_MAGNETS),
    "fingertip coils on": ("hand_stabilisation_tips", {}),
    "fingertip coils off": ("hand_stabilisation_tips", COILS_OFF),
}
held = {
    label: cosim.run(name, overrides={**SHORT, **ov, "parts.ball.pulse_amplitude": PULSE})
    for label, (name, ov) in RUNS.items()
}
for label, ds in held.items():
    print(f"{label:20s} {ds.attrs['outcome']}")

# %% [markdown]
# **What to read from it:** with the magnets the ball rests against the palm,
# where the magnets' pull (0.37 N at 20 mm) exceeds its weight (0.29 N); without
# them it hangs on the fingertips. The same pulse moves it about as far either
# way: the magnets pull the ball onto the palm, not into the fingertips. After
# the pulse the magnets do not bring the ball back to the palm: a few
# millimetres lower their pull (falling with the fourth power of the distance)
# is below its weight, and it ends on the fingertips like the ball without
# magnets. The second pair of curves is `hand_stabilisation_tips`: the
# paper's coil on the index and ring fingertips, attracting each other across
# the ball, squeezes it (`tip_loads`: each of those fingers gets the coil's
# magnetic force plus the ball's reaction). Its fingertips carry the coils'
# 52 g, so its grasp differs from the first scene's even with the coils off.

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), layout="constrained", sharex=True)
for k, (label, ds) in enumerate(held.items()):
    t = ds["time"].values * 1e3
    axes[0].plot(t, ds["object_displacement"].values * 1e3, color=f"C{k}", label=label)
    axes[1].plot(
        t, ds["contact_normal_force"].values.sum(axis=1), color=f"C{k}", label=f"{label}: fingertips"
    )
    axes[1].plot(
        t, ds["ball_contact__palm_normal_force"].values, color=f"C{k}", ls="--", label=f"{label}: palm"
    )
axes[0].axhline(5.0, color="0.5", ls=":", label="survival tolerance")
axes[0].set_ylabel("displacement from the held pose [mm]")
axes[1].set_ylabel("normal force [N]")
axes[0].set_title(f"{PULSE} downward pulse")
axes[1].set_title("who carries the ball")
for ax in axes:
    ax.set_xlabel("time [ms]")
    ax.legend(fontsize=8)
save(fig, "08_stabilisation")

# %% [markdown]
# ## The largest pulse the grasp survives
#
# `cosim.analysis.grasp.largest_pulse` doubles the amplitude until a run is
# lost, then bisects (survival assumed monotonic in the amplitude; every run is
# kept). Quick mode: a coarse 0.5 N bracket of the "keeps its pose" criterion,
# without magnets only.

# %%
RESOLUTION = 0.5 if QUICK else 0.02  # [N]
CRITERIA = (
    {"keeps its pose (5 mm)": "5 mm"}
    if QUICK
    else {"keeps its pose (5 mm)": "5 mm", "not dropped (40 mm)": "40 mm"}
)
searches = {}
for criterion, tol in CRITERIA.items():
    for label, ov in CASES.items() if not QUICK else [("without magnets", NO_MAGNETS)]:
        o = {**SHORT, **ov, "parts.ball.hold_tolerance": tol}
        searches[(criterion, label)] = grasp.largest_pulse(
            "hand_stabilisation", o, start=1.0, resolution=RESOLUTION
        )
for (criterion, label), sr in searches.items():
    print(
        f"{criterion:24s} {label:16s} survives {sr.survived:.3f} N, lost at {sr.lost:.3f} N ({len(sr.runs)} runs)"
    )

# %% [markdown]
# Every run of the searches: its final displacement against the amplitude. A
# lost run ends beyond the criterion's tolerance; the runs that drop the ball
# end hundreds of millimetres away, in free fall.
#
# **What to read from it:** the palm and ball magnets change little. For
# "keeps its pose" the threshold is about the same with and without them (1.69
# against 1.75 N in the full run: the magnets are 4 % worse); for "not dropped"
# they add about 0.3 N (4.33 against 4.02 N, 8 % better), because their pull
# still acts while the ball is pushed through the fingertips. The fingertip
# pair of `hand_stabilisation_tips`, bisected the same way (docs/hand.md, not
# run here), raises the downward thresholds by about a fifth: 2.86 against
# 2.34 N (5 mm) and 6.02 against 5.16 N (40 mm).

# %%
fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
for k, ((criterion, label), sr) in enumerate(searches.items()):
    amps = [a for a, _, _ in sr.runs]
    disp = [d * 1e3 for _, _, d in sr.runs]
    ax.semilogy(amps, np.maximum(disp, 1e-3), "o", color=f"C{k}", label=f"{criterion}, {label}")
ax.set_xlabel("pulse amplitude [N]")
ax.set_ylabel("final displacement [mm]")
ax.legend(fontsize=8)
save(fig, "08_largest_pulse")
