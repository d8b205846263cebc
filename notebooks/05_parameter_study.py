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
# # 5 · A parameter study: which coil currents guide the fingertip, and which can hold on?
#
# The guidance scene (notebook 2) pulls a misplaced fingertip onto a target
# magnet in a tenth of a second or so. Whether a design *works* depends on two
# more questions: from how far away does a given coil current still guide the
# fingertip onto the target, and, once it has landed, can the coil hold the
# grasp for as long as the task needs without cooking its winding (insulation
# class B, 130 °C)?
#
# The paper's coil has a thermal time constant of about 10.5 min
# ($C_\text{th} R_\text{th}$ = 21 J/K × 30 K/W, `models/parameters/paper_coil.toml`),
# so the 0.3 s approach warms it by a fraction of a kelvin: the temperature of
# the approach cannot decide feasibility. What heats the winding is the *hold*
# after the fingertip lands. This notebook therefore runs two studies with
# `cosim.study(...)` (docs/studies.md), each into its own HDF5 file, reads them
# back **from the files** and plots from those:
#
# 1. **guidance**: coil current × offset of the target, the `guidance` scene
#    for 0.3 s: did the fingertip reach the target, and when;
# 2. **hold**: coil current, the `long_hold` scene (coil and target magnet at
#    contact, 0.5 s macro steps): the winding temperature and the holding force
#    over the hold.
#
# A design (current, offset) is then *feasible* for a hold of duration $D$ when
# the fingertip is guided onto the target within 250 ms, the winding stays
# below class B over the hold, and the coil holds the target with the force the
# `long_hold` scene asks for. The coil is driven by the same constant voltage
# through the approach and the hold, named by the current it gives at 20 °C;
# the paper's constant *current* is compared in study 2, and a varying drive
# is notebook 7.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) runs tiny studies
# (2 currents × 2 offsets for 0.1 s, a 2 min hold) into a temporary directory;
# `full` (the default) runs the grids below into `out/05_*.h5` (about 3
# minutes on two cores in a Jupyter kernel, about 5 as a plain script, which
# runs the cases one after another; mostly the 100 guidance cases) and writes
# the figures as PNG files to `COSIM_FIGURES` (default `out/figures`).

# %%
import os
import shutil
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr
from matplotlib import colors
from matplotlib.patches import Patch

import cosim
from cosim.config import params as cosim_params
from cosim.config import scene as cosim_scene
from cosim.core.events import first_crossing
from cosim.study import store as study_store
from cosim.study.feasible import feasible_region, hold_samples, limit_current

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

if QUICK:
    GUIDANCE_CURRENTS = [0.05, 0.41]  # [A], steady current at 20 degC
    OFFSETS = [20, 30]  # [mm] along the paper's offset direction [25, 10, 4]
    GUIDANCE_STOP = 0.1  # [s]
    HOLD_CURRENTS = [0.02, 0.05, 0.41, 0.8]  # [A]
    HOLD_STOP, HOLD_INTERVAL = 120, 5  # [s]
    HOLDS = [1, 2]  # hold durations of the feasibility maps [min]
    _tmp = tempfile.TemporaryDirectory(prefix="cosim_nb05_")  # removed when the kernel exits
    DATA = Path(_tmp.name)
else:
    GUIDANCE_CURRENTS = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.41, 0.475, 0.55, 0.8]
    OFFSETS = [20, 22, 24, 26, 27.2, 28, 29, 30, 31, 33]
    GUIDANCE_STOP = 0.3
    # a fine current grid for the hold (it is cheap), holding every guidance current
    HOLD_CURRENTS = sorted(
        set(GUIDANCE_CURRENTS) | {0.03, 0.035, 0.04, 0.045} | {round(0.025 * k, 3) for k in range(1, 33)}
    )
    HOLD_STOP, HOLD_INTERVAL = 3600, 5  # a 60 min hold, > 5 thermal time constants
    HOLDS = [5, 20, 60]  # a short task, the long_hold scene's 20 min, a hold near the steady state
    DATA = Path("out")
# A process pool spawns workers that import the calling script; run as a plain script this
# notebook has no `if __name__ == "__main__":` guard, so there it runs the cases in this
# process (docs/studies.md, "Running"). In a Jupyter kernel the pool is safe.
WORKERS = 1 if QUICK or hasattr(sys.modules["__main__"], "__file__") else 2


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


def fresh(path):
    """Delete a previous result file and its journal: the study fingerprint does not cover the
    model sources (docs/studies.md, "Resuming"), so a notebook run always recomputes."""
    path.unlink(missing_ok=True)
    shutil.rmtree(path.with_name(path.name + ".cases"), ignore_errors=True)


def numbers(values):
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")
print(f"study files in {DATA.resolve()}; {WORKERS} worker(s)")

# %% [markdown]
# ## Study 1: coil current × offset in the guidance scene
#
# The study file below is the bundled example `studies/guidance_current_offset.toml`
# (same scene, offset direction, metrics and success criteria) with the grid of
# this run: in full mode the currents go on past the paper's 0.41 A up to
# 0.8 A, so that the thermal limit of the hold has something to cut, and the
# offsets are finer around the range where guidance stops working. The current
# is the coil's steady current at 20 °C (`derive = "current_at_R20"`: the study
# sets the voltage to current × 25 Ω). Success: contact within 250 ms and the
# winding below its limit during the approach. The notebook writes the file
# next to its HDF5 output and runs it with `cosim.study`.

# %%
GUIDANCE_TOML = f"""\
[study]
name = "nb05_guidance_current_offset"
description = "Guidance scene: coil current x offset of the target along the paper's [25, 10, 4] mm."
scene = "guidance"
design = "grid"

[master]
stop_time = {{ value = {GUIDANCE_STOP:g}, unit = "s" }}

[parameters.current]
key = "parts.coil.voltage"
derive = "current_at_R20"
values = {numbers(GUIDANCE_CURRENTS)}
unit = "A"

[parameters.offset]
key = "parts.target.offset"
direction = [25, 10, 4]
values = {numbers(OFFSETS)}
unit = "mm"

[results]
metrics = ["contact_time", "final_gap", "peak_coil_temperature", "min_temperature_margin"]

[success]
contact_time = {{ max = 250, unit = "ms" }}
min_temperature_margin = {{ min = 0, unit = "K" }}
"""
DATA.mkdir(parents=True, exist_ok=True)
guidance_toml = DATA / "05_guidance_current_offset.toml"
guidance_h5 = DATA / "05_guidance_current_offset.h5"
guidance_toml.write_text(GUIDANCE_TOML)
fresh(guidance_h5)
ran = cosim.study(guidance_toml, out=guidance_h5, workers=WORKERS, progress=False)
print(study_store.summary(ran))

# %% [markdown]
# ## Reading the study back from its HDF5 file
#
# Everything below is read from the file (`xarray.load_dataset(..., engine="h5netcdf")`),
# not from the object `cosim.study` returned: the file is what a study leaves
# behind. It has one dimension per parameter (`current` [A], `offset` [m]), the
# metrics on that grid, `status` per case and `success` (1: all criteria met).
# The table prints the contact time of every case; "-" means no contact within
# the run.

# %%
g = xr.load_dataset(guidance_h5, engine="h5netcdf")
currents = g["current"].values  # [A]
offsets = g["offset"].values * 1e3  # [mm]
contact = g["contact_time"].transpose("offset", "current").values * 1e3  # [ms], NaN: no contact
guided = g["success"].transpose("offset", "current").values == 1
T_amb = float(cosim_params.load("paper_coil", "coil").values["T_amb"])  # [K]
approach_warming = float(g["peak_coil_temperature"].max()) - T_amb  # [K]

print(
    f"file {guidance_h5}: {g.attrs['n_cases']} cases, {g.attrs['n_ok']} ok, stop time {g.attrs['stop_time']:g} s"
)
print("contact time [ms]; offset [mm] down, current [A] across")
print("offset  " + "".join(f"{c:>8g}" for c in currents))
for k, off in enumerate(offsets):
    row = "".join(f"{v:8.1f}" if np.isfinite(v) else f"{'-':>8}" for v in contact[k])
    print(f"{off:6.1f}  {row}")
print("smallest current that guides the fingertip onto the target within 250 ms, per offset:")
for k, off in enumerate(offsets):
    ok = currents[guided[k]]
    print(f"  {off:5.1f} mm: " + (f"{ok.min():g} A" if ok.size else "none of the currents"))
print(f"the approach warms the winding by at most {approach_warming:.3f} K")

# %% [markdown]
# ## The success map
#
# Each cell is one case: one column per current of the grid (equally wide,
# labelled with the current), the offset up. The colour is
# the contact time; grey cells never touched the target within the run;
# a cross marks a contact later than the 250 ms criterion. The dashed line is
# the paper's offset (27.2 mm); the paper's current, 0.41 A, is marked on the
# current axis.
#
# **What to read from it:** the range is set by the distance, not by the
# current. Above about 0.1 A the columns hardly differ: the coil's iron core
# contributes a remanent moment that saturates (tanh(i / 0.05 A)), so more
# current adds little pull, while the dipole force falls as $1/r^4$ with the
# distance. Below a few tens of milliamperes the guided range shrinks fast.
# The printed list above gives, for each offset, the smallest current that
# still guides.


# %%
def edges(c):
    """Cell edges halfway between the centres ``c``."""
    c = np.asarray(c, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 1, c[0] + 1])
    mid = (c[1:] + c[:-1]) / 2
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def current_axis(ax):
    """One column per grid current, labelled with its value."""
    labels = [f"{c:g}" + (" (paper)" if np.isclose(c, 0.41) else "") for c in currents]
    ax.set_xticks(np.arange(len(currents)), labels, rotation=45, ha="right", rotation_mode="anchor")
    ax.set_xlim(-0.5, len(currents) - 0.5)
    ax.set_xlabel("coil current at 20 °C [A] (one column per grid value)")


def column(current):
    """The x of ``current`` on a current axis: interpolated in log(current) between the
    columns, NaN outside the grid."""
    if not currents[0] <= current <= currents[-1]:
        return np.nan
    return float(np.interp(np.log(current), np.log(currents), np.arange(len(currents))))


cx, cy = edges(np.arange(len(currents))), edges(offsets)  # columns: grid index of the current
fig, ax = plt.subplots(figsize=(9, 6), layout="constrained")
ax.pcolormesh(cx, cy, np.where(np.isnan(contact), 1.0, np.nan), cmap=colors.ListedColormap(["0.85"]))
mesh = ax.pcolormesh(cx, cy, contact, cmap="viridis")
for k, off in enumerate(offsets):
    for j in range(len(currents)):
        v = contact[k, j]
        text = f"{v:.0f}" if np.isfinite(v) else "-"
        dark = np.isfinite(v) and mesh.norm(v) < 0.6  # white text on the dark end of the map
        ax.text(j, off, text, ha="center", va="center", fontsize=7, color="w" if dark else "0.2")
        if np.isfinite(v) and not guided[k, j]:
            ax.plot(j, off, "x", color="r", ms=16, mew=1, alpha=0.7)
ax.axhline(27.2, color="k", ls="--", lw=1, label="paper's offset 27.2 mm")
current_axis(ax)
ax.set(
    ylabel="offset of the target [mm]",
    title=f"guidance: time to contact (grey: no contact within {g.attrs['stop_time'] * 1e3:g} ms)",
)
handles = ax.get_legend_handles_labels()[0]
handles += [
    Patch(color="0.85", label="no contact"),
    plt.Line2D([], [], color="r", marker="x", ls="none", ms=8, label="contact after 250 ms"),
]
fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8)
fig.colorbar(mesh, ax=ax, label="time to contact [ms]")
save(fig, "05_success_map")

# %% [markdown]
# ## Study 2: holding the target, coil current × hold duration
#
# The `long_hold` scene is the grasp after landing: the coil and the target
# magnet at contact, coaxial and attracting, stepped at 0.5 s, the winding
# temperature resolved by the coil FMU. It has no `[report]` table, so the
# study adds one through `[overrides]` (`"report.coil" = "coil"`), which makes
# the run datasets carry `coil_temperature` and the metrics
# `peak_coil_temperature` and `min_temperature_margin`. The hold duration is
# not swept case by case: one run per current at the longest hold keeps the
# winding temperature every few seconds (`timeseries`), and the peak
# temperature over a hold of duration $D$ is the largest sample up to $D$.
# The force on the target (`magnetics__target_magnetic_force`) is kept too:
# the grasp must also *hold*, with the scene's required holding force.
#
# The coil is voltage-driven. Warming raises the winding's resistance by
# 0.39 %/K, so at a fixed voltage the current, and the heating, fall as it
# warms. The paper specifies a *current* of 0.41 A; for comparison the cell
# also asks `cosim.api.schedule("long_hold")` for its baseline, the paper's
# 0.41 A held by an ideal current driver (docs/scheduling.md, "Baselines"),
# and co-simulates the same current behind the scene's current-controlled
# driver (`drive = "current"`, the README's "Current-driven coil").

# %%
HOLD_TOML = f"""\
[study]
name = "nb05_long_hold_current"
description = "Long hold at contact: coil current (voltage-driven), winding temperature over the hold."
scene = "long_hold"
design = "grid"

[master]
stop_time = {{ value = {HOLD_STOP:g}, unit = "s" }}

[overrides]
"report.coil" = "coil"

[parameters.current]
key = "parts.coil.voltage"
derive = "current_at_R20"
values = {numbers(HOLD_CURRENTS)}
unit = "A"

[results]
metrics = ["peak_coil_temperature", "min_temperature_margin"]
timeseries = ["coil_temperature", "coil_current", "magnetics__target_magnetic_force"]
interval = {{ value = {HOLD_INTERVAL:g}, unit = "s" }}

[success]
min_temperature_margin = {{ min = 0, unit = "K" }}
"""
hold_toml = DATA / "05_long_hold_current.toml"
hold_h5 = DATA / "05_long_hold_current.h5"
hold_toml.write_text(HOLD_TOML)
fresh(hold_h5)
ran = cosim.study(hold_toml, out=hold_h5, workers=WORKERS, progress=False)
print(study_store.summary(ran))

h = xr.load_dataset(hold_h5, engine="h5netcdf")
hold_scene = cosim_scene.load("long_hold")
coil = cosim_params.load("paper_coil", "coil").values
T_LIMIT = float(coil["T_limit"])  # [K], class B
F_REQUIRED = float(hold_scene.schedule["holding_force"])  # [N]
V_MAX = float(hold_scene.schedule["voltage_max"])  # [V], the scene's driver limit
R20 = float(np.median(h["parts.coil.voltage"].values / h["current"].values))  # [Ohm]
i_hold = h["current"].values  # [A]
t_hold = h["time"].values  # [s]
T = h["coil_temperature"].transpose("current", "time").values  # [K]
peak = np.maximum.accumulate(T, axis=1)  # [K] peak winding temperature over a hold of t_hold
toward = np.subtract(hold_scene.parts["coil"]["position"], hold_scene.parts["target"]["position"])
toward = toward / np.linalg.norm(toward)
attraction = h["magnetics__target_magnetic_force"].transpose("current", "time", "xyz").values @ toward  # [N]
holding = np.min(attraction[:, t_hold > 0], axis=1)  # [N] weakest attraction over the hold

tau = float(coil["C_th"]) * float(coil["R_th"])  # [s]
print(f"thermal time constant C_th R_th = {tau / 60:.1f} min (at a fixed resistance)")
limit_time = np.array([first_crossing(t_hold, T[j], T_LIMIT, "up") for j in range(len(i_hold))])  # [s]
print(
    f"file {hold_h5}: {h.attrs['n_cases']} cases, hold {h.attrs['stop_time'] / 60:g} min; "
    f"class B {T_LIMIT - 273.15:g} degC, required holding force {F_REQUIRED:g} N"
)
print(
    "current [A] | peak winding temperature [degC] | reaches class B after | current at the end [A] | weakest hold [N]"
)
for j, cur in enumerate(i_hold):
    when = f"{limit_time[j] / 60:.1f} min" if np.isfinite(limit_time[j]) else "never"
    print(
        f"  {cur:6.3f} | {peak[j, -1] - 273.15:7.1f} | {when:>9} | "
        f"{h['coil_current'].values[j, -1]:.3f} | {holding[j]:.2f}"
    )

# the current limits on the hold study's grid (cosim.study.feasible.limit_current: NaN if never
# reached, or already reached at the lowest current)
i_weak = limit_current(i_hold, holding, F_REQUIRED)  # least current that holds [A]
print(f"least current that holds the target with {F_REQUIRED:g} N: {i_weak * 1e3:.1f} mA (interpolated)")
hold_end = dict(zip(HOLDS, hold_samples(t_hold, np.multiply(HOLDS, 60)), strict=True))  # sample of D
i_hot = {hold: limit_current(i_hold, peak[:, n], T_LIMIT) for hold, n in hold_end.items()}  # [A]
for hold, i in i_hot.items():
    print(
        f"hold of {hold:g} min: "
        + (
            f"class B is reached above {i:.3f} A (interpolated)"
            if np.isfinite(i)
            else "class B is not reached"
        )
    )
print(f"the {V_MAX:g} V driver limit of the long_hold scene: {V_MAX / R20:.3f} A at 20 degC")

baseline = cosim.api.schedule("long_hold")
b_current = float(baseline["baseline_current"].values[0])  # [A]
b_class = float(baseline["baseline_class_limit_time"].values[0])  # [s]
paper = int(np.argmin(np.abs(i_hold - b_current)))
print(
    f"the paper's {b_current:g} A with an ideal current driver (scheduler baseline, prediction): class B after "
    f"{b_class:.1f} s = {b_class / 60:.1f} min"
)
# the same constant current co-simulated: the coil behind the current-controlled driver
# (drive = "current", a 30 V ceiling so that the driver never limits; the README, "Current-driven coil")
driven = cosim.run(
    "long_hold",
    overrides={
        "parts.coil.drive": "current",
        "parts.coil.current": f"{b_current} A",
        "parts.coil.voltage": "",  # removed: the driver sets the voltage
        "parts.coil.voltage_max": "30 V",
        "report.coil": "coil",  # long_hold has no [report]: this adds coil_temperature
        # the whole hold, at least the scene's schedule horizon (the scene requires it)
        "scene.stop_time": f"{max(HOLD_STOP, float(hold_scene.schedule['horizon']))} s",
    },
)
d_time = driven["time"].values  # [s]
d_T = driven["coil_temperature"].values  # [K]
d_class = first_crossing(d_time, d_T, T_LIMIT, "up")  # [s] NaN: below class B throughout
print(
    f"the paper's {b_current:g} A behind the current driver (co-simulation, 30 V ceiling): "
    + (
        f"class B after {d_class:.1f} s = {d_class / 60:.1f} min"
        if np.isfinite(d_class)
        else f"below class B for {HOLD_STOP / 60:g} min"
    )
)
print(
    f"the same {i_hold[paper]:g} A at 20 degC from a fixed {i_hold[paper] * R20:.2f} V (this study): "
    f"peak {peak[paper, -1] - 273.15:.1f} degC in {t_hold[-1] / 60:g} min, "
    f"{peak[paper, -1] - peak[paper, np.searchsorted(t_hold, t_hold[-1] * 5 / 6)]:.2f} K of it in the last sixth"
)

# %% [markdown]
# ## Peak winding temperature over current × hold duration
#
# Left: the peak winding temperature (filled contours) for every current of
# the hold study and every hold duration up to the run's stop time. The thick
# black line is class B; the hatched region beyond it is where the hold
# overheats the winding, the narrow hatched band at the lowest currents is
# where the coil holds the target with less than the required force. The white
# dotted line is the paper's 0.41 A, the dash-dotted one the largest current
# the `long_hold` scene's 12 V driver gives at 20 °C. Right: the winding
# temperature against time for a few currents, read from the file (solid), and
# the paper's 0.41 A held by an ideal current driver (dashed, the scheduler's
# prediction over its 20 min horizon) and co-simulated behind the
# current-controlled driver (dotted, over the whole hold; the two should lie
# on each other).
#
# **What to read from it:** at a fixed voltage the winding warms towards a
# steady state within a few thermal time constants, and as it warms its
# resistance rises and the current falls (the table's "current at the end").
# So the class-B line turns vertical for long holds: below that current (the
# value printed for the longest hold) a voltage-driven coil can hold for ever;
# above it, the table gives how long it may hold. The paper's current *held
# constant* by a current driver gets no such relief: it crosses class B after
# the time printed above, which is why a long hold at 0.41 A needs either a
# current schedule (notebook 7) or a voltage drive.

# %%
D_min = t_hold / 60  # [min]
fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 5.5), layout="constrained", width_ratios=[1.15, 1])
levels = np.arange(20, max(40, np.ceil((peak.max() - 273.15) / 10) * 10) + 1, 10)
cf = ax.contourf(i_hold, D_min, (peak - 273.15).T, levels=levels, cmap="inferno")
fig.colorbar(cf, ax=ax, label="peak winding temperature over the hold [°C]")
if (peak >= T_LIMIT).any():
    ax.contour(i_hold, D_min, peak.T - 273.15, levels=[T_LIMIT - 273.15], colors="k", linewidths=2.5)
    ax.contourf(
        i_hold, D_min, peak.T - 273.15, levels=[T_LIMIT - 273.15, np.inf], colors="none", hatches=["//"]
    )
weak = holding < F_REQUIRED
if weak.any():
    ax.axvspan(i_hold[0], i_hold[weak].max(), facecolor="none", edgecolor="c", hatch="\\\\", lw=0)
ax.axvline(b_current, color="w", ls=":", lw=1.5)
ax.axvline(V_MAX / R20, color="c", ls="-.", lw=1.2)
ax.set(
    xlabel="coil current at 20 °C [A]",
    ylabel="hold duration [min]",
    title="peak winding temperature, voltage-driven coil",
)
ax.legend(
    handles=[
        plt.Line2D([], [], color="k", lw=2.5, label=f"class B {T_LIMIT - 273.15:g} °C"),
        Patch(facecolor="none", edgecolor="k", hatch="//", label="above class B"),
        Patch(facecolor="none", edgecolor="c", hatch="\\\\", label=f"holds < {F_REQUIRED:g} N"),
        plt.Line2D([], [], color="w", ls=":", label=f"paper's {b_current:g} A"),
        plt.Line2D([], [], color="c", ls="-.", label=f"{V_MAX:g} V driver limit"),
    ],
    fontsize=8,
    loc="upper right",
    facecolor="0.6",
)

show = [c for c in (0.2, 0.41, 0.5, 0.6, 0.8) if np.isclose(i_hold, c).any()]
for k, c in enumerate(show):
    j = int(np.argmin(np.abs(i_hold - c)))
    bx.plot(D_min, T[j] - 273.15, color=f"C{k}", label=f"{c:g} A at 20 °C, fixed {c * R20:.2f} V")
bt = baseline["time"].values
bT = baseline["baseline_coil_temperature"].values[0]
bx.plot(bt / 60, bT - 273.15, "k--", label=f"{b_current:g} A, ideal current driver (scheduler)")
bx.plot(
    d_time / 60,
    d_T - 273.15,
    "k:",
    lw=2.5,
    label=f"{b_current:g} A behind the current driver (co-simulation)",
)
bx.axhline(T_LIMIT - 273.15, color="r", lw=1, label="class B")
bx.set(
    xlabel="time since the grasp [min]",
    ylabel="winding temperature [°C]",
    title="winding temperature during the hold",
    xlim=(0, D_min[-1]),
)
bx.legend(fontsize=8)
save(fig, "05_hold_temperature")

# %% [markdown]
# ## The feasible region
#
# The two studies combined on the guidance grid, for each hold duration in
# the panel titles: a cell is feasible (green) when the fingertip was guided
# onto the target within 250 ms (study 1) *and*, at the same current, the
# winding stays below class B over the hold and the coil holds the target with
# the required force (study 2). Red: guided, but the hold overheats the
# winding; blue: guided, but too weak to hold; grey: not guided (hatched where
# the hold would fail as well). The dashed lines are the same two limits
# interpolated on the finer current grid of the hold study, with their values
# on top. The approach warms the winding by the fraction of a kelvin printed
# under the first table, so the hold is taken to start at the ambient
# temperature.
#
# **What to read from it:** the feasible region is a band in current. Its
# lower edge is set by the holding force (a few tens of milliamperes), which
# is stricter than guidance from close by; its upper edge is the class-B limit
# and moves down as the hold gets longer; its extent in offset is the guidance
# range, which is almost the same for every current in the band. The printed
# lines give the current window and the largest offset for each hold.

# %%
# cosim.study.feasible: category 0 feasible, 1 guided but above class B, 2 guided but holds
# < F_REQUIRED, 3 not guided; indexed [hold, offset, current]
region = feasible_region(
    guided=guided,
    currents=currents,  # [A]
    offsets=g["offset"].values,  # [m]
    hold_currents=i_hold,  # [A]
    hold_time=t_hold,  # [s]
    temperature=T,  # [K]
    attraction=attraction,  # [N]
    holds=np.multiply(HOLDS, 60),  # [s]
    temperature_limit=T_LIMIT,  # [K]
    holding_force=F_REQUIRED,  # [N]
)
cmap = colors.ListedColormap(["#4daf4a", "#e41a1c", "#377eb8", "0.85"])
fig, axes = plt.subplots(1, len(HOLDS), figsize=(5.5 * len(HOLDS), 5.5), layout="constrained")
for n, (ax, hold) in enumerate(zip(np.atleast_1d(axes), HOLDS, strict=True)):
    ax.pcolormesh(cx, cy, region.category[n], cmap=cmap, vmin=-0.5, vmax=3.5, edgecolors="w", linewidth=0.5)
    for k, j in zip(*np.nonzero(region.hold_fails[n]), strict=True):
        ax.fill_between(cx[j : j + 2], cy[k], cy[k + 1], facecolor="none", edgecolor="0.5", hatch="//", lw=0)
    for i, colour in ((region.hot_current[n], "#e41a1c"), (region.weak_current, "#377eb8")):
        x = column(i) if np.isfinite(i) else np.nan
        if np.isfinite(x):
            ax.axvline(x, color=colour, lw=1.5, ls="--")
            ax.annotate(
                f"{i:.3g} A",
                (x, 1),
                xycoords=("data", "axes fraction"),
                xytext=(0, 3),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
                color=colour,
            )
    ax.axhline(27.2, color="k", ls=":", lw=1)
    current_axis(ax)
    ax.set_ylabel("offset of the target [mm]")
    ax.set_title(f"feasible designs, hold of {hold:g} min", pad=14)
    print(region.summary(n))
fig.legend(
    handles=[
        Patch(color=cmap(0), label="feasible"),
        Patch(color=cmap(1), label="guided, hold above class B"),
        Patch(color=cmap(2), label=f"guided, holds < {F_REQUIRED:g} N"),
        Patch(color=cmap(3), label="not guided within 250 ms"),
        Patch(facecolor="0.85", edgecolor="0.5", hatch="//", label="not guided, hold fails too"),
        plt.Line2D([], [], color="#e41a1c", ls="--", label="class-B current limit (hold study)"),
        plt.Line2D([], [], color="#377eb8", ls="--", label="least holding current (hold study)"),
        plt.Line2D([], [], color="k", ls=":", label="paper's offset 27.2 mm"),
    ],
    loc="outside lower center",
    ncol=4,
    fontsize=8,
)
save(fig, "05_feasible_region")

# %% [markdown]
# ## Conclusion
#
# * **Guidance** is limited by the distance: the printed list gives, per
#   offset, the smallest current on the grid that pulls the fingertip onto the
#   target within 250 ms. Beyond about 0.1 A the current barely matters,
#   because the core's moment saturates, and beyond some offset no current on
#   the grid guides within 250 ms.
# * **Temperature** is decided by the hold, not by the approach. "The longest
#   hold at the paper's 0.41 A" depends on the driver: from a fixed 10.25 V
#   the winding levels off at the printed peak (its small rise over the last
#   sixth of the hold shows the steady state is reached), below class B, so
#   the hold is not limited; held at 0.41 A by a current driver, it lasts only
#   the printed time before the winding passes class B.
# * **Feasible designs** form a band: from the least current that holds the
#   target (printed) up to the class-B limit of the hold (printed per hold),
#   for offsets up to the guidance range. A longer hold lowers only the upper
#   edge; the lower edge and the reach in offset stay.
#
# Caveats: the studies assume the same constant voltage for the approach and
# the hold, the current being the steady current at 20 °C; currents above
# 12 V / 25 Ω = 0.48 A exceed the driver of the `long_hold` scene and are
# included to locate the thermal limit; the current-driven comparison is one
# co-simulation (the coil behind the current-controlled driver, with a 30 V
# ceiling so that it never limits) set against the scheduler's ideal current,
# not a study over currents; the hold is simulated at a fixed contact geometry
# (`long_hold`), not as the continuation of each guidance run; and at the
# smallest offsets the magnets start a few millimetres apart, where the
# point-dipole model is outside its validity (docs/physics.md, "Validity of the dipole model").
