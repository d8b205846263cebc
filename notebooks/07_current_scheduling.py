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
# # 7 · Current scheduling: optimal schedule vs constant current, temperature against the limit
#
# The paper drives its electromagnet with a constant 0.41 A. Two things go
# wrong with a constant current: held for minutes it heats the winding past
# its insulation class (class B, 130 °C), and during a guidance motion it
# slams the fingertip onto the target. `cosim.api.schedule(scene)` finds the
# piecewise-constant coil-voltage schedule of least Joule energy that does the
# job within the limits of the scene's `[schedule]` table, and
# `cosim.run(scene, schedule=ds)` replays that schedule through the FMU
# co-simulation and checks it (docs/scheduling.md).
#
# Two bundled scenes:
#
# * `long_hold` (`models/scenes/long_hold.toml`): the coil holds an N52 magnet
#   at contact for 20 minutes after a 1 s ramp; the attraction must stay at or
#   above 5 N and the winding at or below 130 °C minus a 10 K margin;
# * `guidance_soft_landing` (`models/scenes/guidance_soft_landing.toml`): the
#   guidance motion of notebook 2, but the fingertip must arrive on the target
#   at a prescribed time with a bounded approach speed and then be held.
#
# Each is compared with constant-current baselines (an ideal current driver
# holding the current while the winding warms): the paper's 0.41 A, and for the
# landing the constant current that arrives at the same time.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) solves the soft landing
# on a coarse grid through scene overrides (5 voltage intervals instead of 20,
# Radau degree 2 instead of 3, a gap tolerance of 0.5 mm instead of 0.1 mm),
# because every IPOPT iteration and every baseline simulation of that
# 34-state problem costs a noticeable fraction of a second; the long hold is
# cheap and runs as bundled in both modes. `full` (the default)
# uses both scenes as bundled and writes the figures as PNG files to
# `COSIM_FIGURES` (default `out/figures`).

# %%
import json
import os
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import cosim
from cosim.config import scene as cosim_scene
from cosim.core.events import crossing, first_crossing
from cosim.schedule import replay as replay_mod

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

# scene overrides (dotted keys as in `cosim run --set`); None: the scene as bundled
HOLD_OVERRIDES = None
SOFT_OVERRIDES = (
    {"schedule.intervals": 5, "schedule.collocation_degree": 2, "schedule.gap_tolerance": "0.5 mm"}
    if QUICK
    else None
)

C0 = 273.15  # [K] at 0 degC


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")
print(f"overrides: long_hold {HOLD_OVERRIDES}, guidance_soft_landing {SOFT_OVERRIDES}")

# %% [markdown]
# ## Long hold: the schedule and the paper's constant current
#
# `cosim.api.schedule("long_hold")` returns the schedule dataset: the
# prediction on the time axis `time` (the scene's model integrated by CVODES
# under the optimal voltage: `coil_voltage`, `coil_current`,
# `coil_temperature`, `power`, `energy`, `holding_force`), the decision grid
# (`node_time`, `interval_voltage`: what a replay applies), the baselines on
# the same time axis (`baseline_*`, dimension `baseline`) with their energy and
# the times at which they cross the temperature bound and the class-B limit,
# and the solver's status. The cell prints what the schedule costs and how hot
# each drive gets; the least current that gives the holding force comes from
# the pre-solve feasibility check (`attrs["feasibility"]`).

# %%
t0 = time.perf_counter()
hold = cosim.api.schedule("long_hold", overrides=HOLD_OVERRIDES)
hold_schedule_time = time.perf_counter() - t0
hs = json.loads(hold.attrs["settings"])  # the [schedule] table, SI
hold_feas = json.loads(hold.attrs["feasibility"])
th = hold["time"].values  # [s]
kp = list(hold["baseline"].values).index("paper")
ramp, need = hs["ramp"], hs["holding_force"]
T_class, T_bound = hs["temperature_max"], float(hold["temperature_bound"])  # [K]
held = th >= ramp

E_opt = float(hold["optimal_energy"])
E_paper = float(hold["baseline_energy"][kp])
i_paper = float(hold["baseline_current"][kp])
T_peak = float(hold["peak_coil_temperature"])
T_paper_peak = float(hold["baseline_peak_temperature"][kp])
t_paper_bound = float(hold["baseline_limit_time"][kp])
t_paper_class = float(hold["baseline_class_limit_time"][kp])
V_paper = hold["baseline_coil_voltage"].values[kp]
t_paper_vmax = first_crossing(th, V_paper, hs["voltage_max"], "up")  # [s], NaN: never
i_opt = hold["coil_current"].values[held]
V_opt = hold["coil_voltage"].values[held]

print(
    f"api.schedule('long_hold'): {hold_schedule_time:.2f} s; IPOPT {hold.attrs['solver_status']}, "
    f"{hold.attrs['iterations']} iterations, {hold.attrs['nlp_variables']} NLP variables; "
    f"{hold.sizes['interval']} voltage intervals to {hs['horizon']:g} s (ramp {ramp:g} s)"
)
print(
    f"least current for {need:g} N at contact: {hold_feas['required_current'] * 1e3:.1f} mA; "
    f"largest force any current gives: {hold_feas['force_cap']:.2f} N"
)
print(
    f"optimal schedule: {i_opt.min() * 1e3:.1f}-{i_opt.max() * 1e3:.1f} mA at {V_opt.min():.3f}-{V_opt.max():.3f} V "
    f"after the ramp; holding force >= {float(hold['min_holding_force']):.3f} N (required {need:g} N)"
)
print(
    f"  energy {E_opt:.1f} J; peak winding temperature {T_peak - C0:.2f} degC: "
    f"margin {T_class - T_peak:.1f} K to class B ({T_class - C0:g} degC), "
    f"{T_bound - T_peak:.1f} K to the bound {T_bound - C0:g} degC"
)
print(
    f"paper's constant {i_paper:g} A: energy {E_paper:.0f} J = {E_paper / E_opt:.0f} x the schedule "
    f"(the schedule saves {1 - E_opt / E_paper:.1%}); peak {T_paper_peak - C0:.1f} degC"
)
print(
    f"  crosses the bound {T_bound - C0:g} degC at {t_paper_bound:.1f} s ({t_paper_bound / 60:.1f} min), "
    f"class B {T_class - C0:g} degC at {t_paper_class:.1f} s ({t_paper_class / 60:.1f} min); "
    f"needs more than voltage_max = {hs['voltage_max']:g} V after {t_paper_vmax:.0f} s "
    f"({V_paper.max():.1f} V at the end)"
)

# %% [markdown]
# ### Figure: 20 minutes of holding
#
# Top row: the drive voltage (the baseline's is $R(T)\,i_b$, the voltage an
# ideal current driver must supply as the winding's resistance rises), the
# current and the holding force along the line of centres against the required
# 5 N (dotted). Bottom row: the winding temperature against the class-B limit
# (solid black) and the bound the schedule must respect (limit minus margin,
# dotted), with the baseline's crossing times marked; the Joule energy since
# $t = 0$ and the Joule power, both on log scales.
#
# **What to read from it:** the optimal schedule is simply the least current
# that still gives 5 N (slightly above the printed least current: the NLP
# keeps 1 % off the force bound), its voltage creeping up as the winding's
# resistance rises with the small warming printed above. The paper's 0.41 A
# gives far more force than needed, and its Joule heat drives the winding
# through the bound and then through class B at the marked times, before the
# hold is over; to keep its current the driver would also need more than the
# 12 V supply. The energy ratio printed above is the price of the constant
# current: the soft core saturates, so the force grows only slowly with the
# current beyond the least current, while the heat grows as $i^2$.

# %%
tm = th / 60.0  # [min]
E_paper_t = hold["baseline_cumulative_energy"].values[kp]  # [J], the baseline's energy since t = 0
fig, axes = plt.subplots(2, 3, figsize=(15, 8), sharex=True, layout="constrained")
opt_style = {"color": "C0", "lw": 1.8, "label": "optimal schedule"}
base_style = {"color": "C3", "lw": 1.3, "ls": "--", "label": f"constant {i_paper:g} A (paper)"}
panels = [
    ("coil_voltage", 1.0, 0.0, "drive voltage [V]", "voltage"),
    ("coil_current", 1e3, 0.0, "coil current [mA]", "current"),
    ("holding_force", 1.0, 0.0, "holding force [N]", "holding force (line of centres)"),
    ("coil_temperature", 1.0, -C0, "winding temperature [°C]", "winding temperature"),
    ("energy", 1.0, 0.0, "Joule energy since t = 0 [J]", "energy"),
    ("power", 1.0, 0.0, "Joule power R(T) i² [W]", "power"),
]
for ax, (name, f, off, ylabel, title) in zip(axes.flat, panels, strict=True):
    ax.plot(tm, hold[name].values * f + off, **opt_style)
    base = E_paper_t if name == "energy" else hold[f"baseline_{name}"].values[kp]
    ax.plot(tm, base * f + off, **base_style)
    ax.set(ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
axes[0, 0].axhline(hs["voltage_max"], color="k", lw=0.8, ls=":", label=f"voltage_max {hs['voltage_max']:g} V")
axes[0, 2].axhline(need, color="k", lw=0.8, ls=":", label=f"required {need:g} N")
ax = axes[1, 0]
ax.axhline(T_class - C0, color="k", lw=1.0, label=f"class B {T_class - C0:g} °C")
ax.axhline(T_bound - C0, color="k", lw=0.8, ls=":", label=f"bound {T_bound - C0:g} °C (limit - margin)")
for t_cross, level, lab in ((t_paper_bound, T_bound, "bound"), (t_paper_class, T_class, "class B")):
    if np.isfinite(t_cross):
        ax.plot(t_cross / 60, level - C0, "o", color="C3", mfc="none", ms=8)
        ax.annotate(
            f"{lab} at {t_cross / 60:.1f} min",
            (t_cross / 60, level - C0),
            xytext=(-95, 8 if lab == "class B" else -16),
            textcoords="offset points",
            fontsize=8,
            color="C3",
        )
for ax in (axes[0, 0], axes[0, 1], axes[1, 2]):
    ax.set_yscale("log")
axes[1, 1].set(yscale="log", ylim=(max(E_opt * 1e-3, 1e-3), None))
if np.isfinite(t_paper_vmax):
    axes[0, 0].plot(t_paper_vmax / 60, hs["voltage_max"], "o", color="C3", mfc="none", ms=8)
    axes[0, 0].annotate(
        f"above {hs['voltage_max']:g} V after {t_paper_vmax / 60:.1f} min",
        (t_paper_vmax / 60, hs["voltage_max"]),
        xytext=(10, -18),
        textcoords="offset points",
        fontsize=8,
        color="C3",
    )
for ax in axes.flat:
    ax.legend(fontsize=7.5)
for ax in axes[1]:
    ax.set_xlabel("time [min]")
fig.suptitle(
    f"long_hold: optimal schedule {E_opt:.1f} J vs constant {i_paper:g} A {E_paper:.0f} J over "
    f"{hs['horizon'] / 60:.0f} min"
)
save(fig, "07_long_hold_schedule")

# %% [markdown]
# ## Long hold: replaying the schedule through the coil FMU
#
# The schedule above is a prediction of the monolithic model. The replay
# `cosim.run("long_hold", schedule=hold)` puts a schedule unit in front of the
# coil FMU (its voltage input follows `interval_voltage` on `node_time`) and
# runs the ordinary co-simulation: the coil FMU integrates current and winding
# temperature with its own CVODE over 0.5 s macro steps, the magnetic block
# computes the force on the target. The run's attribute
# `schedule_verification` holds the largest |co-simulation − prediction| of
# current and temperature up to the horizon and the constraint checks in the
# co-simulation (voltage, current, temperature, holding force from the ramp's
# end on). The cell prints those checks, then the largest differences over the
# whole run (current, temperature and the holding force the magnetic block
# computed, projected on the line of centres) and when they occur.

# %%
t0 = time.perf_counter()
hold_run = cosim.run("long_hold", overrides=HOLD_OVERRIDES, schedule=hold)
hold_replay_time = time.perf_counter() - t0
hold_ver = json.loads(hold_run.attrs["schedule_verification"])
tr = hold_run["time"].values  # [s]
hold_scene = cosim_scene.load("long_hold", HOLD_OVERRIDES)
r = np.asarray(hold_scene.parts["target"]["position"]) - np.asarray(hold_scene.parts["coil"]["position"])
force_run = hold_run["magnetics__coil_magnetic_force"].values @ (r / np.linalg.norm(r))  # attraction [N]
replay = {
    "coil_current": hold_run["coil__current"].values,
    "coil_temperature": hold_run["coil__temperature"].values,
    "holding_force": force_run,
}
diff = {name: y - np.interp(tr, th, hold[name].values) for name, y in replay.items()}
k_max = {name: int(np.argmax(np.abs(d))) for name, d in diff.items()}

print(
    f"replay: {hold_replay_time:.2f} s, status {hold_run.attrs['status']}, {hold_run.attrs['macro_steps']} macro "
    f"steps of {hold_run.attrs['macro_step']:g} s"
)
for line in replay_mod.report_lines(hold_run):
    print(line)
print(
    f"largest |co-simulation - prediction| over the whole run: current "
    f"{abs(diff['coil_current'][k_max['coil_current']]) * 1e6:.3g} uA at t = {tr[k_max['coil_current']]:.1f} s, "
    f"temperature {abs(diff['coil_temperature'][k_max['coil_temperature']]) * 1e3:.3g} mK at "
    f"t = {tr[k_max['coil_temperature']]:.0f} s, holding force "
    f"{abs(diff['holding_force'][k_max['holding_force']]) * 1e3:.3g} mN at t = {tr[k_max['holding_force']]:.1f} s"
)

print(
    f"temperature discrepancy up to the horizon: {hold_ver['discrepancy']['temperature'] / hold_ver['tolerance']['temperature']:.2%} "
    f"of temperature_tolerance = {hold_ver['tolerance']['temperature']:g} K"
)

# %% [markdown]
# ### Figure: prediction and co-simulation, long hold
#
# Top row: the co-simulation (markers, every few samples) on the prediction
# (lines) for current, temperature and holding force. Bottom row: the
# difference co-simulation − prediction on the co-simulation's samples (note
# the units: µA, mK, mN).
#
# **What to read from it:** the two computations are independent (the
# prediction integrates the generated C function of the whole problem with
# CVODES at rtol 1e-8, the replay steps the coil FMU with its own CVODE
# through the master at 0.5 s). The printed temperature discrepancy, as a
# fraction of the scene's `temperature_tolerance`, says how closely the
# schedule does in the co-simulated plant what the optimiser predicted; the
# checks printed above say whether the replayed hold keeps the force and the
# temperature bound. The isolated spikes in the current difference sit at
# interval boundaries, where the voltage steps, and are of the order of the
# coil FMU's relative integration tolerance (1e-6) times the current.

# %%
fig, axes = plt.subplots(2, 3, figsize=(15, 7), sharex=True, layout="constrained")
every = max(1, len(tr) // 60)
rows = [
    ("coil_current", 1e3, 0.0, "coil current [mA]", 1e6, "current difference [µA]"),
    ("coil_temperature", 1.0, -C0, "winding temperature [°C]", 1e3, "temperature difference [mK]"),
    ("holding_force", 1.0, 0.0, "holding force [N]", 1e3, "force difference [mN]"),
]
for j, (name, f, off, ylabel, fd, dlabel) in enumerate(rows):
    ax = axes[0, j]
    ax.plot(th / 60, hold[name].values * f + off, color="C0", lw=1.5, label="prediction (schedule dataset)")
    ax.plot(
        tr[::every] / 60,
        replay[name][::every] * f + off,
        "o",
        color="C1",
        ms=3.5,
        mfc="none",
        label="co-simulation (coil FMU replay)",
    )
    ax.set(ylabel=ylabel, title=name.replace("_", " "))
    ax.legend(fontsize=7.5)
    ax.grid(alpha=0.3)
    ax = axes[1, j]
    ax.plot(tr / 60, diff[name] * fd, color="C1", lw=1.0)
    ax.axhline(0, color="grey", lw=0.6)
    ax.set(xlabel="time [min]", ylabel=dlabel, title=f"{name.replace('_', ' ')}: co-simulation - prediction")
    ax.grid(alpha=0.3)
axes[0, 2].axhline(need, color="k", lw=0.8, ls=":", label=f"required {need:g} N")
axes[0, 2].legend(fontsize=7.5)
fig.suptitle("long_hold: the schedule replayed through the co-simulation")
save(fig, "07_long_hold_replay")

# %% [markdown]
# ## Soft landing: the schedule against the constant current of the same arrival
#
# `guidance_soft_landing` asks for more: the fingertip must reach the target
# exactly at the arrival time (gap = 0 at `horizon`), with an approach speed at
# most `approach_speed_max` there, and an attraction of at least
# `holding_force` at contact, so the landed fingertip is held against the
# finger's spring. The baselines are the paper's 0.41 A and `same_arrival`:
# the constant current, found by bisection, whose fingertip reaches the target
# at the same arrival time. The landing speed of the schedule is taken from its
# prediction at first contact if it touches before the arrival time (a coarse
# schedule can), otherwise at the arrival time. The schedule is then replayed
# through the full FMU co-simulation (finger FMU, coil FMU, magnetic block,
# Gauss-Seidel with third-order coupling) and its gap compared with the
# prediction; the replay's own approach speed at contact is one of its checks.
#
# This is the expensive cell: every baseline simulation and every IPOPT
# iteration evaluates the 34-state finger-and-coil model; the cell prints how
# long the solve and the replay took.

# %%
t0 = time.perf_counter()
soft = cosim.api.schedule("guidance_soft_landing", overrides=SOFT_OVERRIDES)
soft_schedule_time = time.perf_counter() - t0
t0 = time.perf_counter()
soft_run = cosim.run("guidance_soft_landing", overrides=SOFT_OVERRIDES, schedule=soft)
soft_replay_time = time.perf_counter() - t0

ss = json.loads(soft.attrs["settings"])
tsd = soft["time"].values  # [s]
names = [str(b) for b in soft["baseline"].values]
ka, kb = names.index("same_arrival"), names.index("paper")
E_soft = float(soft["optimal_energy"])
E_same = float(soft["baseline_energy"][ka])
E_soft_paper = float(soft["baseline_energy"][kb])
v_bound = ss["approach_speed_max"]
soft_ver = json.loads(soft_run.attrs["schedule_verification"])

# the replay's gap and closing speed of fingertip and (fixed) target
trs = soft_run["time"].values  # [s]
r_tip = soft_run["target__position"].values - soft_run["finger__tip_position"].values
closing_run = np.sum(r_tip * soft_run["finger__tip_velocity"].values, axis=1) / np.linalg.norm(r_tip, axis=1)
gap_run = soft_run["gap"].values  # [m]
contact_run = float(soft_run["contact_time"])  # [s], NaN: no contact
within = trs <= ss["horizon"] * (1 + 1e-12)
gap_diff = gap_run[within] - np.interp(trs[within], tsd, soft["gap"].values)
k_gap = int(np.argmax(np.abs(gap_diff)))
# the prediction's landing: its first contact if it touches before the arrival time, else the
# arrival time itself (gap at the arrival within the collocation error of zero)
g_pred, v_pred = soft["gap"].values, soft["approach_speed"].values
land = crossing(tsd, g_pred)  # the gap reaching 0 (cosim.core.events)
if land.index > 0:
    t_land, v_land = land.time, land.interpolate(v_pred)
else:
    t_land, v_land = float(tsd[-1]), float(v_pred[-1])
E_run = float(
    np.sum(
        np.diff(trs[within])
        * 0.5
        * (soft_run["coil__power"].values[within][1:] + soft_run["coil__power"].values[within][:-1])
    )
)

print(
    f"api.schedule('guidance_soft_landing'): {soft_schedule_time:.1f} s (baselines "
    f"{soft.attrs['baseline_time']:.1f} s, {1 + soft.attrs['refinements']} IPOPT solve(s), "
    f"{soft.attrs['iterations_total']} iterations); IPOPT {soft.attrs['solver_status']}"
    + ("" if soft.attrs["solver_certified"] else " (last iterate feasible, optimality not certified)")
)
print(
    f"  {soft.sizes['interval']} voltage intervals of {ss['horizon'] / soft.sizes['interval'] * 1e3:g} ms, "
    f"Radau degree {ss['collocation_degree']}, {soft.attrs['nlp_variables']} NLP variables"
)
print(
    f"optimal schedule: {soft['interval_voltage'].values.min():.3f}-{soft['interval_voltage'].values.max():.3f} V, "
    f"current <= {soft['coil_current'].values.max() * 1e3:.1f} mA, energy {E_soft * 1e3:.3f} mJ; "
    f"gap {float(soft['arrival_gap']) * 1e3:.3g} mm at the arrival time {ss['horizon'] * 1e3:g} ms, "
    f"attraction there {float(soft['min_holding_force']):.2f} N (required {ss['holding_force']:g} N)"
)
print(
    f"  prediction lands at {t_land * 1e3:.1f} ms with {v_land * 1e3:.1f} mm/s "
    f"(bound {v_bound * 1e3:g} mm/s: {v_land / v_bound:.2f} x the bound)"
)
for k, name in enumerate(names):
    print(
        f"constant {float(soft['baseline_current'][k]) * 1e3:.1f} mA ({name}): energy "
        f"{float(soft['baseline_energy'][k]) * 1e3:.3f} mJ = {float(soft['baseline_energy'][k]) / E_soft:.3g} x the schedule; "
        f"contact at {float(soft['baseline_contact_time'][k]) * 1e3:.1f} ms at "
        f"{float(soft['baseline_approach_speed'][k]) * 1e3:.0f} mm/s "
        f"= {float(soft['baseline_approach_speed'][k]) / v_bound:.1f} x the bound"
    )
print(
    f"the schedule saves {1 - E_soft / E_same:.1%} of the same-arrival constant current's energy and lands "
    f"{float(soft['baseline_approach_speed'][ka]) / v_land:.1f} x slower (prediction)"
)
print(f"replay through the FMU co-simulation: {soft_replay_time:.1f} s, status {soft_run.attrs['status']}")
for line in replay_mod.report_lines(soft_run):
    print(line)
print(
    f"largest gap discrepancy {abs(gap_diff[k_gap]) * 1e3:.3g} mm at t = {trs[within][k_gap] * 1e3:.1f} ms; "
    + (
        f"co-simulated contact at {contact_run * 1e3:.1f} ms"
        if np.isfinite(contact_run)
        else "no co-simulated contact"
    )
    + f"; co-simulated Joule energy to the arrival time {E_run * 1e3:.3f} mJ (prediction {E_soft * 1e3:.3f} mJ)"
)

# %% [markdown]
# ### Figure: the landing
#
# Top row: the drive voltage and the coil current (log scales) of the
# schedule, the same-arrival constant current and the paper's 0.41 A (the
# replayed current dotted), and the difference of the replay's gap from the
# prediction up to the arrival. Bottom row: the gap to the target, the same
# near the arrival (the co-simulation continues after it: the replay holds the
# last interval's voltage), and the closing speed of fingertip and target up
# to each motion's first contact (log scale), with the landing-speed bound
# (dotted); the circles mark the speed at contact. The dashed vertical is the
# arrival time. The closing speed of the baselines is −d(gap)/dt of their
# sampled gap (the dataset keeps only their speed at contact).
#
# **What to read from it:** the schedule starts with a low voltage, raises it
# through the middle of the motion and drops it again before the arrival, so
# that the fingertip, which the dipole attraction ($\propto 1/r^4$) would
# otherwise speed up as the gap closes, decelerates into the target: the
# bound applies at contact, and in flight the schedule's fingertip may well be
# faster than it. A constant current has no such freedom: the one that
# arrives at the same time accelerates over the last millimetres and lands at
# a multiple of the bound (printed above); the paper's 0.41 A arrives far
# earlier and faster still. The replay's gap follows the prediction to within
# the printed discrepancy; whether the co-simulated landing keeps every bound
# is the list of checks printed above.

# %%
tms = tsd * 1e3  # [ms]
base_speed = soft["baseline_closing_speed"].values  # (baseline, time) [m/s], -d(gap)/dt
t_contact = [float(soft["baseline_contact_time"][k]) for k in range(len(names))]  # [s]
styles = {
    "same_arrival": {"color": "C2", "lw": 1.3, "ls": "--"},
    "paper": {"color": "C3", "lw": 1.0, "ls": "-."},
}
opt = {"color": "C0", "lw": 1.8}
rep = {"color": "C1", "lw": 1.1, "ls": ":"}


def label(k):
    return f"constant {float(soft['baseline_current'][k]) * 1e3:.1f} mA ({names[k]})"


fig, axes = plt.subplots(2, 3, figsize=(16, 8.5), layout="constrained")
for ax, (name, f, ylabel, title) in zip(
    axes[0, :2],
    (
        ("coil_voltage", 1.0, "drive voltage [V]", "voltage"),
        ("coil_current", 1e3, "coil current [mA]", "current"),
    ),
    strict=True,
):
    ax.plot(tms, soft[name].values * f, label="optimal schedule (prediction)", **opt)
    for k, b in enumerate(names):
        ax.plot(tms, soft[f"baseline_{name}"].values[k] * f, label=label(k), **styles[b])
    ax.set(ylabel=ylabel, title=title, yscale="log")
axes[0, 1].plot(
    trs * 1e3, soft_run["coil__current"].values * 1e3, label="schedule replayed (co-simulation)", **rep
)
ax = axes[0, 2]
ax.plot(trs[within] * 1e3, gap_diff * 1e3, color="C1", lw=1.2)
ax.axhline(0, color="grey", lw=0.6)
ax.axhline(
    ss["gap_tolerance"] * 1e3,
    color="k",
    lw=0.8,
    ls=":",
    label=f"gap_tolerance ±{ss['gap_tolerance'] * 1e3:g} mm",
)
ax.axhline(-ss["gap_tolerance"] * 1e3, color="k", lw=0.8, ls=":")
ax.set(ylabel="gap, co-simulation - prediction [mm]", title="replay against prediction")
for ax, zoom in ((axes[1, 0], False), (axes[1, 1], True)):
    ax.plot(tms, soft["gap"].values * 1e3, label="optimal schedule (prediction)", **opt)
    ax.plot(trs * 1e3, gap_run * 1e3, label="schedule replayed (co-simulation)", **rep)
    for k, b in enumerate(names):
        ax.plot(tms, soft["baseline_gap"].values[k] * 1e3, label=label(k), **styles[b])
    ax.axhline(0, color="grey", lw=0.6)
    ax.set(ylabel="gap to the target [mm]", title="gap near the arrival" if zoom else "gap")
    if zoom:  # the last 30 ms before the arrival and the hold after it
        t_lo = ss["horizon"] - 0.03
        g_top = float(np.interp(t_lo, tsd, soft["gap"].values)) * 1e3
        g_low = min(float(gap_run[trs >= t_lo].min()), float(soft["gap"].values.min())) * 1e3
        ax.set(xlim=(t_lo * 1e3, trs[-1] * 1e3), ylim=(g_low - 0.1 * g_top, 1.1 * g_top))
ax = axes[1, 2]
landed = tsd <= t_land
ax.plot(tms[landed], v_pred[landed] * 1e3, label="optimal schedule (prediction)", **opt)
before = trs <= (contact_run if np.isfinite(contact_run) else trs[-1])
ax.plot(trs[before] * 1e3, closing_run[before] * 1e3, label="schedule replayed (co-simulation)", **rep)
for k, b in enumerate(names):
    to_contact = tsd <= t_contact[k]
    ax.plot(tms[to_contact], base_speed[k, to_contact] * 1e3, label=label(k), **styles[b])
    ax.plot(
        t_contact[k] * 1e3,
        float(soft["baseline_approach_speed"][k]) * 1e3,
        "o",
        mfc="none",
        ms=9,
        color=styles[b]["color"],
    )
ax.plot(t_land * 1e3, v_land * 1e3, "o", mfc="none", ms=9, color="C0")
ax.axhline(v_bound * 1e3, color="k", lw=0.9, ls=":", label=f"landing-speed bound {v_bound * 1e3:g} mm/s")
ax.set(ylabel="closing speed [mm/s]", title="approach speed (up to contact)", yscale="log", ylim=(1, None))
for ax in axes.flat:
    ax.axvline(ss["horizon"] * 1e3, color="k", lw=0.8, ls="--")
    ax.grid(alpha=0.3)
    ax.set_xlabel("time [ms]")
for ax in axes.flat:
    ax.legend(fontsize=7, loc="lower right" if ax in (axes[1, 2], axes[0, 2]) else "best")
fig.suptitle(
    f"guidance_soft_landing: arrival at {ss['horizon'] * 1e3:g} ms (dashed); energy {E_soft * 1e3:.2f} mJ "
    f"vs {E_same * 1e3:.2f} mJ (same arrival) and {E_soft_paper * 1e3:.0f} mJ (paper)"
)
save(fig, "07_soft_landing")

# %% [markdown]
# ## Summary of this run
#
# The cell collects the numbers the conclusion rests on, from the datasets
# above.

# %%
failed = {
    scene: [name for name, c in ver["constraints"].items() if not c["ok"]]
    for scene, ver in (("long_hold", hold_ver), ("guidance_soft_landing", soft_ver))
}
print("long_hold (20 min at >= 5 N):")
print(
    f"  energy: schedule {E_opt:.1f} J, constant {i_paper:g} A {E_paper:.0f} J -> {1 - E_opt / E_paper:.1%} saved "
    f"({E_paper / E_opt:.0f} x)"
)
print(
    f"  winding: schedule peaks at {T_peak - C0:.2f} degC, {T_class - T_peak:.1f} K below class B; "
    f"the constant current passes {T_bound - C0:g} degC at {t_paper_bound / 60:.1f} min, "
    f"class B at {t_paper_class / 60:.1f} min, and reaches {T_paper_peak - C0:.0f} degC"
)
print(
    f"  replay: temperature within {hold_ver['discrepancy']['temperature'] * 1e3:.3g} mK of the prediction; "
    + ("every constraint holds" if not failed["long_hold"] else f"violated: {failed['long_hold']}")
)
print(f"guidance_soft_landing ({soft.sizes['interval']} intervals, arrival at {ss['horizon'] * 1e3:g} ms):")
print(
    f"  landing speed: schedule {v_land * 1e3:.1f} mm/s (bound {v_bound * 1e3:g}), "
    f"same-arrival constant current {float(soft['baseline_approach_speed'][ka]) * 1e3:.0f} mm/s, "
    f"paper {float(soft['baseline_approach_speed'][kb]) * 1e3:.0f} mm/s"
)
print(
    f"  energy: schedule {E_soft * 1e3:.2f} mJ, same arrival {E_same * 1e3:.2f} mJ ({1 - E_soft / E_same:.1%} saved), "
    f"paper {E_soft_paper * 1e3:.0f} mJ"
)
print(
    f"  replay: gap within {soft_ver['discrepancy']['gap'] * 1e3:.3g} mm of the prediction; "
    + (
        "every constraint holds"
        if not failed["guidance_soft_landing"]
        else f"violated: {failed['guidance_soft_landing']}"
    )
)

# %% [markdown]
# ## Conclusion
#
# The summary above answers the notebook's three questions:
#
# * **Energy saved.** Holding 5 N for 20 minutes, the optimal schedule costs a
#   small fraction of the constant 0.41 A's energy (the printed saving): the
#   soft core saturates, so the least current that gives the force (printed in
#   the first long-hold cell) is a small fraction of 0.41 A, and the Joule
#   heat goes as the square of the current. For the landing, the saving
#   against the constant current of the same arrival is modest; the gain there
#   is the landing speed, not the energy.
# * **Temperature margin.** The schedule's winding barely warms (the printed
#   peak) and keeps the printed margin to class B. The constant current crosses
#   the scene's bound (class B minus its 10 K margin) and then class B itself
#   at the printed times, before the 20-minute hold is over, and its driver
#   would need more than the 12 V supply (first long-hold cell).
# * **Landing.** The constant current that arrives at the same time lands at a
#   multiple of the speed bound; the schedule lands at about the bound, and
#   its replay through the FMU co-simulation follows the prediction to the
#   printed gap discrepancy, with the constraint checks printed (the replay's
#   approach speed is one of them). In quick mode the landing is solved on 5
#   intervals with Radau degree 2 and a looser gap tolerance (0.5 mm), so its
#   numbers differ from the full run: the NLP imposes the speed bound at the
#   arrival time on a model without the contact law, so a coarse schedule's
#   prediction can touch a few milliseconds early and a few per cent above the
#   bound. The landing is open loop and sensitive near contact
#   (docs/scheduling.md).
#
# The schedules and their replays use the scenes' own models (the same CasADi
# functions the FMUs are exported from), so they are only as good as those:
# the point-dipole force at contact distance is an estimate (notebook 2), and
# the coil's thermal parameters (30 K/W, 21 J/K in `paper_coil.toml`) are
# estimates, so the crossing times move with them.
