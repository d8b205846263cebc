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
# # 9 · Inverse design: which magnet, coil and current capture the fingertip
#
# The other notebooks ask what a given design does. A designer asks the
# inverse question. The fingertip may miss its target anywhere in a box of
# offsets: which magnet, which coil and which current pull it on every time,
# below insulation class B, within a mass and a voltage budget?
# `cosim.design(spec)` answers it (docs/design.md):
#
# 1. a cheap **capture criterion** from the same CasADi models as the FMUs.
#    Along the straight path to the target, the tip's compliant displacement
#    under the dipole pull must exceed the distance already travelled. The
#    margin is min λ − 1;
# 2. a **gradient-based search** (CasADi + IPOPT) of magnet grade and size,
#    turns, wire gauge, core size and current, with the worst case over the
#    region's sample points as a smooth constraint, and the catalogue choices
#    by enumeration and by rounding with re-optimisation;
# 3. **verification by co-simulation**: the chosen design's points of the
#    region run through the study runner. The design counts as verified only
#    where co-simulation agrees.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) designs for two offsets
# (the paper's [25, 10, 4] mm and [27, 12, 6] mm) with the magnet fixed to the
# paper's Ø10 × 5 mm, and co-simulates those two points for 0.2 s. `full` (the
# default) runs `designs/guidance_capture.toml`: a box of offsets, N42/N52
# magnets of standard sizes, the eight corners co-simulated, and the comparison
# with the paper's design. That takes several minutes on two cores. Full mode
# writes the figures as PNG files to `COSIM_FIGURES` (default `out/figures`).

# %%
import json
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import cosim
from cosim.design import criterion, verify
from cosim.design import spec as spec_mod

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))
SPEC = Path("designs/guidance_capture.toml")

QUICK_CHANGES = {  # the full spec, cut down for the tests
    'offset_low = { value = [23, 8, 2], unit = "mm" }\n': "",
    'offset_high = { value = [27, 12, 6], unit = "mm" }\n': 'offsets = { value = [[25, 10, 4], [27, 12, 6]], unit = "mm" }\n',
    'grades = ["N42", "N52"]': 'grades = ["N52"]',
    'magnet_diameter = { min = 5, max = 12, unit = "mm" }': 'magnet_diameter = { min = 10, max = 10, unit = "mm" }',
    'magnet_height = { min = 2, max = 5, unit = "mm" }': 'magnet_height = { min = 5, max = 5, unit = "mm" }',
    'design = "grid"': 'design = "points"',
    'stop_time = { value = 0.6, unit = "s" }': 'stop_time = { value = 0.2, unit = "s" }',
    "baseline = true": "baseline = false",
}


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


WORK = tempfile.TemporaryDirectory(prefix="cosim-design-")  # removed by the last cell (or at exit)
work = Path(WORK.name)
spec_path = SPEC
if QUICK:
    text = SPEC.read_text()
    for old, new in QUICK_CHANGES.items():
        text = text.replace(old, new)
    spec_path = work / "quick.toml"
    spec_path.write_text(text)
print(
    f"mode: {MODE}; spec: {spec_path}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}"
)

# %% [markdown]
# ## The spec
#
# The spec is data, validated like a scene. It names the scene (guidance),
# the region of target offsets, the design variables and their bounds, the
# constraints (class B over a 60 s hold once every 4 minutes, a 12 V supply,
# at most 60 g of coil, at most 25 mm across and 25 mm long) and the
# objective: the lightest coil with a worst-case capture margin of 0.2.

# %%
spec = spec_mod.load(spec_path)
print(f"scene {spec.scene.name}: {len(spec.offsets)} NLP points of the region, pressures {spec.pressures} Pa")
print("bounds (SI):", {k: tuple(round(x, 6) for x in v) for k, v in spec.bounds.items()})
print("constraints:", {k: v for k, v in spec.constraints.items()})

# %% [markdown]
# ## The criterion on the paper's design
#
# λ(s) along the approach path for the paper's own coil (52 g, 0.41 A) and
# magnet (N52 at the paper's B_r = 1 T). Where λ drops below 1, a static
# equilibrium exists before contact and the criterion predicts that the tip
# stalls. The paper's [25, 10, 4] mm closes. Farther along the same direction,
# the margin vanishes at about 31.8 mm. In co-simulation the tip still lands
# from 30 mm but no longer from 33 mm (docs/studies.md).

# %%
base = verify.baseline_properties(spec)  # the scene's own coil and magnet
state = criterion.tip_state(spec.scene, spec.finger, spec.pressures[0], base["mass"])
direction = np.array([25.0, 10.0, 4.0]) / np.linalg.norm([25.0, 10.0, 4.0])
fig, ax = plt.subplots(figsize=(6.5, 4))
for dist_mm in (27.2, 30.0, 31.5, 33.0):
    o = dist_mm * 1e-3 * direction
    fr = np.linspace(0.01, 1.0, 200)
    lam = criterion.lambdas(
        state.a0, state.C, o, state.a0, base["m_coil"], base["m_target"], base["contact"], fr
    )
    s_mm = fr * (dist_mm - base["contact"] * 1e3)
    ax.plot(
        s_mm,
        lam,
        label=f"{dist_mm:g} mm: margin {criterion.margin(state, o, state.a0, base['m_coil'], base['m_target'], base['contact']):.2f}",
    )
ax.axhline(1.0, c="k", lw=0.8)
ax.set_ylim(0, 6)
ax.set_xlabel("distance travelled along the path s [mm]")
ax.set_ylabel("λ(s) = u·C F(s) / s [1]")
ax.set_title("paper design: capture criterion along the paper's offset direction")
ax.legend(fontsize=8)
save(fig, "09_criterion")

# %% [markdown]
# ## Design, verify, compare
#
# `cosim.design` searches, writes the chosen design as parameter sets and a
# scene, co-simulates it over its verification points through the study
# runner, and, in full mode, compares it with the paper's design.

# %%
ds = cosim.design(spec_path, out=work / "result", workers=1 if QUICK else None)
for line in json.loads(ds.attrs["summary"]):
    print(line)
for line in json.loads(ds.attrs["disagreements"]):
    print("disagreement:", line)
print("verified:", bool(ds.attrs["verified"]))

# %% [markdown]
# ## The candidates
#
# Every design the search solved, by its coil mass and its predicted
# worst-case margin. The search minimises mass at a margin of 0.2, so the
# final candidates sit on that line. The lighter a feasible candidate, the
# better its magnet: a stronger grade or a larger size lets a lighter coil
# do the job.

# %%
fig, ax = plt.subplots(figsize=(6.5, 4))
feasible = ds["feasible"].values == 1
ax.scatter(ds["mass"].values[feasible] * 1e3, ds["margin"].values[feasible], s=16, label="feasible")
ax.scatter(
    ds["mass"].values[~feasible] * 1e3,
    ds["margin"].values[~feasible],
    s=16,
    marker="x",
    c="gray",
    label="infeasible",
)
k = int(ds.attrs["chosen_index"])
ax.scatter(
    [ds["mass"].values[k] * 1e3], [ds["margin"].values[k]], s=150, marker="*", c="tab:red", label="chosen"
)
ax.axhline(spec.constraints["margin"], c="k", ls=":", lw=0.8, label="required margin")
ax.set_xlabel("fingertip coil mass [g]")
ax.set_ylabel("predicted worst-case capture margin [1]")
ax.legend(fontsize=8)
save(fig, "09_candidates")

# %% [markdown]
# ## Verification
#
# Each co-simulated point, by its predicted margin and its co-simulated
# contact time. Points with no contact in the stop time are circled. A point
# at positive margin without contact, or at negative margin with contact, is a
# disagreement, and it is listed above.

# %%
fig, ax = plt.subplots(figsize=(6.5, 4))
ct = ds["contact_time"].values * 1e3
stop = (spec.verify["stop_time"] or spec.scene.scene["stop_time"]) * 1e3
shown = np.where(np.isfinite(ct), ct, stop)
for lab in dict.fromkeys(ds["check_design"].values):
    sel = ds["check_design"].values == lab
    ax.scatter(ds["predicted_margin"].values[sel], shown[sel], s=28, label=str(lab))
miss = ds["cosim_success"].values != 1
ax.scatter(
    ds["predicted_margin"].values[miss],
    shown[miss],
    s=90,
    facecolors="none",
    edgecolors="r",
    label="no contact in time",
)
ax.axvline(0.0, c="k", lw=0.8)
ax.set_xlabel("predicted capture margin [1]")
ax.set_ylabel("co-simulated contact time [ms]")
ax.legend(fontsize=8)
save(fig, "09_verification")

# %% [markdown]
# ## The chosen design as a scene
#
# `DIR/design_scene.toml` is the guidance scene with the designed coil (behind
# the current driver) and magnet as parameter overrides. `cosim run` takes it
# as is. `DIR/design_coil.toml` and `DIR/design_magnet.toml` are the parameter
# sets, with a source on every value.

# %%
print((work / "result" / "design_coil.toml").read_text()[:1200])
k = int(ds.attrs["chosen_index"])
print(
    f"chosen: {ds.attrs['chosen']}; coil {ds['mass'].values[k] * 1e3:.1f} g; "
    f"peak winding {ds['T_peak'].values[k] - 273.15:.1f} degC; supply needed {ds['voltage'].values[k]:.2f} V"
)

# %% [markdown]
# ## A current schedule under the soft-iron law
#
# `designs/guidance_boost_hold.toml` holds the grasp for 4 minutes under the
# soft-iron core law (docs/design.md, "Current schedule"). With a constant
# current no coil of at most 40 g closes the paper's offset within class B.
# A boost during the approach followed by a smaller hold current does. The
# search below uses the criterion only. `cosim design` on that spec also
# co-simulates the result, behind the driver FMU it compiles.

# %%
from cosim.design import optimise, search  # noqa: E402
from cosim.errors import CosimError  # noqa: E402

bh_text = Path("designs/guidance_boost_hold.toml").read_text()
constant_text = bh_text.replace('schedule = "boost_hold"', 'schedule = "constant"')
for line in ("hold_current = {", "boost_time = {"):
    constant_text = "\n".join(x for x in constant_text.splitlines() if not x.startswith(line))
for name, text in (("constant", constant_text), ("boost_hold", bh_text)):
    path = work / f"{name}.toml"
    path.write_text(text)
    sp = spec_mod.load(path)
    res = search.search(sp, optimise.coil_constants(sp), "mass")
    if res.best is None:
        try:
            optimise.raise_infeasible(sp, *search.most_margin(sp, optimise.coil_constants(sp)))
        except CosimError as exc:
            print(f"{name}: {str(exc).split('design infeasible: ')[1][:160]} ...")
    else:
        m = res.best.metrics
        print(
            f"{name}: {verify.describe(res.best)}; {m['mass'] * 1e3:.1f} g, peak {m['T_peak'] - 273.15:.1f} degC"
        )

# %% [markdown]
# ## Clean up
#
# The spec, the design's files and the verification studies were written to a
# temporary directory. It is removed here (and, should a cell fail, when the
# kernel exits).

# %%
WORK.cleanup()
print(f"removed {work}: {not work.exists()}")
