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
# # 6 · Accuracy: convergence orders and the work-precision diagram
#
# A co-simulation master steps its units separately and exchanges their
# inputs only at the communication points $t_n = t_0 + n h$; between them
# every unit sees an input *polynomial* extrapolated from earlier points
# (order $k = 0$: zero-order hold, $k = 1$: linear, $k = 2$: quadratic). The
# difference to the solution of the coupled system is the **coupling error**.
# How fast it falls with the macro step $h$, and what a given accuracy costs,
# is the subject of this notebook (docs/numerics.md).
#
# 1. **The linear test system** (`cosim.verification.linear`, `models/testsystems.py`): two
#    one-state FMUs whose coupling is a damped oscillator with a known
#    analytic solution. Here the theory is clean: explicit Jacobi and
#    Gauss-Seidel with extrapolation order $k$ converge with order $k + 1$.
# 2. **The guidance scene** (`cosim.verification.accuracy.run_accuracy`, the function
#    behind `cosim accuracy guidance`): the finger, coil and magnet of
#    notebook 2 against the monolithic reference (the same FMUs as one CVODE
#    system). The work-precision diagram, the observed orders, and why they are
#    not the textbook ones.
#
# **Run size.** `COSIM_NOTEBOOK_MODE=quick` (the tests) uses a few macro steps,
# a short stretch of the guidance approach and a few algorithms, and writes
# its datasets to a temporary folder; `full` (the default) runs the default
# comparison of `cosim accuracy guidance` (every algorithm of
# `accuracy.DEFAULT_SPECS`, macro steps $2h, h, h/2$ of the scene's step, the
# tolerances `accuracy.DEFAULT_TOLERANCES` for the adaptive rows, stop time
# `accuracy.DEFAULT_STOP_TIME`, through contact; the first cell prints them)
# plus the same comparison on the approach alone, writes the accuracy datasets to
# `out/` and the figures as PNG files to `COSIM_FIGURES` (default
# `out/figures`).

# %%
import json
import os
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import NullFormatter

import cosim
from cosim.assembly import results
from cosim.master import MasterSettings
from cosim.verification import accuracy, linear

MODE = os.environ.get("COSIM_NOTEBOOK_MODE", "full")
if MODE not in ("quick", "full"):
    raise ValueError(f"COSIM_NOTEBOOK_MODE must be 'quick' or 'full', got {MODE!r}")
QUICK = MODE == "quick"
FIGURES = Path(os.environ.get("COSIM_FIGURES", "out/figures"))

# (a) the linear test system: macro steps [s] and stop time [s]
LINEAR_STEPS = (0.02, 0.01, 0.005) if QUICK else (0.02, 0.01, 0.005, 0.0025)
LINEAR_STOP_TIME = 1.0
# (b) the guidance scene: the comparison of `cosim accuracy guidance` (full) or a small one (quick)
GUIDANCE_STOP_TIME = 0.03 if QUICK else accuracy.DEFAULT_STOP_TIME  # [s]
GUIDANCE_STEPS = (1e-3, 5e-4) if QUICK else None  # [s]; None: 2h, h, h/2 of the scene's step
GUIDANCE_SPECS = (
    tuple(
        accuracy.parse_spec(s)
        for s in ("jacobi:x0", "gauss-seidel:x1", "gauss-seidel:x1:adaptive", "gauss-seidel:x1:global")
    )
    if QUICK
    else accuracy.DEFAULT_SPECS
)
GUIDANCE_TOLERANCES = (1e-2, 1e-3) if QUICK else accuracy.DEFAULT_TOLERANCES
# where the accuracy datasets go: out/ in full mode, a temporary folder in quick mode
# (removed when the kernel exits)
_TMP = tempfile.TemporaryDirectory(prefix="cosim_nb06_") if QUICK else None
DATA = Path(_TMP.name) if _TMP else Path("out")


def save(fig, name):
    """Write ``fig`` to FIGURES/name.png in full mode (quick mode writes nothing)."""
    if not QUICK:
        FIGURES.mkdir(parents=True, exist_ok=True)
        fig.savefig(FIGURES / f"{name}.png", dpi=120, bbox_inches="tight")
        print(f"wrote {FIGURES / (name + '.png')}")


print(f"mode: {MODE}; figures: {'not written (quick mode)' if QUICK else FIGURES.resolve()}")
print(f"accuracy datasets: {DATA.resolve()}")
print(
    f"guidance comparison: stop time {GUIDANCE_STOP_TIME * 1e3:g} ms; macro steps "
    + (
        ", ".join(f"{h * 1e3:g} ms" for h in GUIDANCE_STEPS)
        if GUIDANCE_STEPS
        else "2h, h, h/2 of the scene's"
    )
    + f"; algorithms {', '.join(s.label for s in GUIDANCE_SPECS)}; "
    f"adaptive tolerances {', '.join(f'{t:g}' for t in GUIDANCE_TOLERANCES)}"
)

# %% [markdown]
# ## (a) The split oscillator: textbook orders
#
# Unit A integrates $x_1' = -\lambda x_1 + \omega u_A$, unit B
# $x_2' = -\lambda x_2 - \omega u_B$, coupled $u_A = x_2$, $u_B = x_1$; together
# a damped oscillator ($\lambda = 0.5$ 1/s, $\omega = 2\pi$ rad/s) with the
# exact solution $x(t) = e^{-\lambda t}\,\mathrm{rot}(\omega t)\,x(0)$. Each unit
# is a model-exchange FMU integrated by CVODE at rtol $10^{-10}$, so what is
# left is the coupling error. The error of a run is
# $\max_t \max(|x_1 - x_1^\text{exact}|, |x_2 - x_2^\text{exact}|)$ over its
# communication points (`cosim.verification.linear.error`, dimensionless like $x$), the
# observed order the least-squares slope of $\log e$ over $\log h$
# (`cosim.verification.accuracy.order`, the same fit as for the guidance scene below). The
# cell runs Jacobi and Gauss-Seidel with $k = 0, 1, 2$ at every step of
# `LINEAR_STEPS` for 1 s and prints the errors and the fitted orders.

# %%
OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi)
ALGORITHMS = ("jacobi", "gauss-seidel")
ORDERS_K = (0, 1, 2)
lin_steps = np.array(LINEAR_STEPS)  # [s]
lin_err = {}  # (algorithm, k) -> error per step [1]
for alg in ALGORITHMS:
    for k in ORDERS_K:
        errs = []
        for h in LINEAR_STEPS:
            r = linear.simulate(
                OSC, MasterSettings(algorithm=alg, step=h, stop_time=LINEAR_STOP_TIME, extrapolation=k)
            )
            if r.status != "ok":
                raise RuntimeError(f"{alg} k={k} h={h}: {r.message}")
            errs.append(linear.error(OSC, r))
        lin_err[alg, k] = np.array(errs)
lin_order = {key: accuracy.order(lin_steps, e) for key, e in lin_err.items()}

print(
    "macro step [ms]:    " + "".join(f"{h * 1e3:>11g}" for h in LINEAR_STEPS) + "   observed order (expected)"
)
for (alg, k), e in lin_err.items():
    print(f"{alg:12s} k = {k}: " + "".join(f"{x:11.2e}" for x in e) + f"   {lin_order[alg, k]:.2f} ({k + 1})")
gs_better = all(np.all(lin_err["gauss-seidel", k] <= lin_err["jacobi", k]) for k in ORDERS_K)
ratio = [float(np.mean(lin_err["jacobi", k] / lin_err["gauss-seidel", k])) for k in ORDERS_K]
print(
    f"Gauss-Seidel at least as accurate as Jacobi at every step and order: {gs_better}; "
    "mean error ratio Jacobi / Gauss-Seidel for k = 0, 1, 2: " + ", ".join(f"{x:.1f}" for x in ratio)
)

# %% [markdown]
# ## Error against macro step on the test system
#
# Log-log, one line per extrapolation order, Jacobi left and Gauss-Seidel
# right; the grey dashed lines have the textbook slopes 1, 2, 3 and pass
# through the largest-step error of the matching order. The legend gives the
# order fitted to this run.
#
# **What to read from it:** on a smooth, linear problem the lines are
# straight and parallel to their reference slopes, the fitted orders printed
# above are close to $k + 1$ (the unit test `tests/unit/test_master_orders.py`
# asserts them to ±0.3), and each extra order of extrapolation buys a factor
# of about $2^{k+1}$ per halving of the step. Gauss-Seidel, whose second unit
# already sees the first unit's new output, has the smaller error constant
# (the printed ratio) but the same order.


# %%
def step_ticks(ax, steps_ms):
    """Plain tick labels at the macro steps of a log axis [ms]."""
    ax.set_xticks(steps_ms, [f"{h:g}" for h in steps_ms])
    ax.xaxis.set_minor_formatter(NullFormatter())


def slope_label(ax, x, y, p):
    ax.annotate(f"slope {p}", (x, y), textcoords="offset points", xytext=(2, -11), fontsize=7, color="0.4")


fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True, layout="constrained")
for ax, alg in zip(axes, ALGORITHMS, strict=True):
    for k in ORDERS_K:
        e = lin_err[alg, k]
        ax.loglog(
            lin_steps * 1e3, e, "o-", color=f"C{k}", label=f"k = {k}: observed order {lin_order[alg, k]:.2f}"
        )
        ax.loglog(
            lin_steps * 1e3,
            e[0] * (lin_steps / lin_steps[0]) ** (k + 1),
            "--",
            color="0.55",
            lw=1,
            label="reference slopes 1, 2, 3" if k == 0 else None,
        )
        slope_label(ax, lin_steps[-1] * 1e3, e[0] * (lin_steps[-1] / lin_steps[0]) ** (k + 1), k + 1)
    step_ticks(ax, lin_steps * 1e3)
    ax.set(
        xlabel="macro step h [ms]",
        ylabel="max error against the analytic solution [1]",
        title=f"split oscillator, {alg}",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
save(fig, "06_linear_orders")

# %% [markdown]
# ## (b) The guidance scene against the monolithic reference
#
# `cosim.verification.accuracy.run_accuracy("guidance", ...)` runs every algorithm at every
# macro step of the ladder (the largest step divided by powers of two) and
# compares all outputs of the non-constant units with the monolithic
# reference (`cosim.verification.reference`: the same FMUs as one CVODE system, rtol
# 1e-10, no coupling). The error is the largest deviation over ports,
# components and the common time grid $t_0 + k h_0$ ($h_0$ the largest step),
# each port divided by its largest reference magnitude, so it is
# dimensionless and 1 means "as large as the signal". The adaptive rows run
# with $h_0$ as the largest step and a tolerance ladder instead of the step
# ladder; their step is the mean step of the run. The reference's own error is
# the same measure between rtol 1e-8 and 1e-10.
#
# The cell first finds when the fingertip reaches the target (a plain scene
# run with the scene's own master settings, up to the comparison's stop
# time). If the comparison runs through contact (full mode), it is repeated
# on the approach alone, with a stop time a few milliseconds before contact,
# to separate the smooth part of the problem from the impact.
# Each dataset is written to HDF5 (`DATA`, printed above) and read back; the
# figures below plot the numbers read from those files.

# %%
scene_run = cosim.run("guidance", stop_time=GUIDANCE_STOP_TIME)
contact_time = float(scene_run["contact_time"])  # [s], NaN: no contact within the stop time
print(
    f"guidance scene: units integrated by {scene_run.attrs['integrator']} at rtol {scene_run.attrs['rtol']:g}; "
    + (
        f"contact at {contact_time * 1e3:.1f} ms"
        if np.isfinite(contact_time)
        else f"no contact by {GUIDANCE_STOP_TIME * 1e3:g} ms"
    )
)


def accuracy_dataset(name, stop_time, steps):
    """Run the comparison, write it to DATA/name.h5 and return the dataset read back from the file."""
    ds = accuracy.run_accuracy(
        "guidance", stop_time=stop_time, steps=steps, specs=GUIDANCE_SPECS, tolerances=GUIDANCE_TOLERANCES
    )
    path = results.write(ds, DATA / f"{name}.h5")
    print(f"wrote {path}")
    return results.read(path)


through_contact = bool(np.isfinite(contact_time) and contact_time < GUIDANCE_STOP_TIME)
acc = {}  # label -> accuracy dataset (read from its file)
main = accuracy_dataset("accuracy_guidance", GUIDANCE_STOP_TIME, GUIDANCE_STEPS)
acc["through contact" if through_contact else "approach only"] = main
h0 = float(main["macro_step"].max())  # [s], the largest step of the ladder
if through_contact:
    # the largest multiple of h0 at most 96 % of the contact time: the approach, without the impact
    approach_stop = h0 * np.floor(0.96 * contact_time / h0 + 1e-9)
    acc["approach only"] = accuracy_dataset(
        "accuracy_guidance_approach", approach_stop, tuple(float(h) for h in main["macro_step"].values)
    )

for label, ds in acc.items():
    print(f"\n=== {label}: 0 to {ds.attrs['stop_time'] * 1e3:g} ms ===")
    print(accuracy.markdown(ds))
    print("observed orders (slope of log error over log mean step):")
    print(accuracy.orders_text(ds))

# %% [markdown]
# ## The work-precision diagram
#
# Error against cost, log-log, one line per algorithm, for the run through
# contact (or, in quick mode, the short approach): left the wall time of each
# co-simulation on this machine, right the number of right-hand-side
# evaluations of the model-exchange units (a measure of work that does not
# depend on the machine's load). The points of a fixed-step line are the
# macro steps of the ladder, those of an adaptive line its tolerances
# (annotated). The grey dashed line is the reference's own error: no
# co-simulation can be judged below it.
#
# **What to read from it:** lower and further left is better. An algorithm
# whose line lies below another at the same cost is more accurate for the
# same work. Compare the adaptive line with the fixed-step ones at equal
# error: the cell after the next figure prints, for each adaptive point, the
# cheapest fixed-step run of the ladder that is at least as accurate.


# %%
def is_adaptive(ds, a):
    return bool(np.all(ds["tolerance"].sel(algorithm=a).values > 0))


def work_precision(ds, fig_title):
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True, layout="constrained")
    for ax, (var, xlabel) in zip(
        axes,
        (
            ("wall_time", "wall time of the co-simulation [s]"),
            ("rhs_evaluations", "right-hand-side evaluations of the units [1]"),
        ),
        strict=True,
    ):
        for n, a in enumerate(ds["algorithm"].values):
            r = ds.sel(algorithm=a)
            adaptive = is_adaptive(ds, a)
            ax.loglog(
                r[var].values,
                r["error"].values,
                "s-" if adaptive else "o-",
                color=f"C{n % 10}",
                lw=2.2 if adaptive else 1.4,
                label=str(a),
            )
            if adaptive:
                for x, y, tol in zip(r[var].values, r["error"].values, r["tolerance"].values, strict=True):
                    ax.annotate(f"tol {tol:g}", (x, y), textcoords="offset points", xytext=(5, 4), fontsize=7)
        ref = float(ds["reference_error"])
        ax.axhline(
            ref,
            color="0.5",
            ls="--",
            lw=1,
            label=f"reference rtol {ds.attrs['reference_rtol_loose']:g} vs {ds.attrs['reference_rtol']:g}",
        )
        ax.set(xlabel=xlabel, ylabel="normalised max error against the reference [1]")
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=8, loc="lower left")
    fig.suptitle(fig_title)
    return fig


first = next(iter(acc))
ds = acc[first]
fig = work_precision(ds, f"work-precision, scene guidance, 0 to {ds.attrs['stop_time'] * 1e3:g} ms ({first})")
save(fig, "06_guidance_work_precision")

# %% [markdown]
# ## Error against macro step on the guidance scene
#
# The same errors against the macro step (adaptive rows: their mean step),
# with the reference slopes 1, 2 and 3 (grey dashed, through the largest-step
# error of the most accurate fixed-step algorithm). In full mode the left
# panel runs through contact, the right one stops just before it; in quick
# mode the one panel is the short approach. The cell prints, per algorithm,
# the fitted orders side by side and the port where the largest error sits.
#
# **What to read from it:** compare the columns of the printed table with
# $k + 1$ (the extrapolation order is the `xK` in each name). On the approach
# alone the problem is smooth, and the fitted orders of the explicit
# algorithms are expected near the $k + 1$ of the test system; through
# contact the lines bend and the fitted orders no longer rise with $k$. In
# quick mode there is only the short approach and two steps per line: a slope
# through two points, a rough indication. The fitted "order" of an adaptive
# row is no convergence order: its mean step is not set by us but follows
# from the tolerance, so it only says how error and chosen step went together.

# %%
fig, axes = plt.subplots(1, len(acc), figsize=(6.2 * len(acc), 4.8), sharey=True, layout="constrained")
axes = np.atleast_1d(axes)
for ax, (label, ds) in zip(axes, acc.items(), strict=True):
    for n, a in enumerate(ds["algorithm"].values):
        r = ds.sel(algorithm=a)
        adaptive = is_adaptive(ds, a)
        ax.loglog(
            r["mean_step"].values * 1e3,
            r["error"].values,
            "s-" if adaptive else "o-",
            color=f"C{n % 10}",
            lw=2.2 if adaptive else 1.4,
            label=f"{a}: {'fitted slope' if adaptive else 'order'} {float(r['order']):.2f}",
        )
    fixed = [a for a in ds["algorithm"].values if not is_adaptive(ds, a)]
    steps = ds["macro_step"].values
    e0 = min(float(ds["error"].sel(algorithm=a).isel(macro_step=0)) for a in fixed)
    for p in (1, 2, 3):
        ax.loglog(steps * 1e3, e0 * (steps / steps[0]) ** p, "--", color="0.55", lw=1)
        slope_label(ax, steps[-1] * 1e3, e0 * (steps[-1] / steps[0]) ** p, p)
    for a in ds["algorithm"].values:
        if is_adaptive(ds, a):
            r = ds.sel(algorithm=a)
            for x, y, tol in zip(
                r["mean_step"].values, r["error"].values, r["tolerance"].values, strict=True
            ):
                ax.annotate(
                    f"tol {tol:g}", (x * 1e3, y), textcoords="offset points", xytext=(4, 5), fontsize=7
                )
    step_ticks(ax, steps * 1e3)
    ax.axhline(float(ds["reference_error"]), color="0.5", ls=":", lw=1, label="reference's own error")
    ax.set(
        xlabel="macro step (adaptive: mean step) [ms]",
        ylabel="normalised max error against the reference [1]",
        title=f"guidance, {label}: 0 to {ds.attrs['stop_time'] * 1e3:g} ms",
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
save(fig, "06_guidance_error_vs_step")

labels = list(acc)
print(f"{'algorithm':28s}" + "".join(f"{lab:>18s}" for lab in labels) + "   worst port (" + labels[0] + ")")
for a in acc[labels[0]]["algorithm"].values:
    cells = "".join(f"{float(acc[lab]['order'].sel(algorithm=a)):18.2f}" for lab in labels)
    ports = sorted(set(acc[labels[0]]["worst_port"].sel(algorithm=a).values.tolist()))
    print(f"{a:28s}{cells}   {', '.join(ports)}")

# %% [markdown]
# ## Why the orders on guidance are not $k + 1$, and what the adaptive master buys
#
# **A non-smooth problem.** The order $k + 1$ of the test system needs smooth
# signals: the extrapolation error of a polynomial of order $k$ is
# $O(h^{k+1})$ only if the extrapolated input has $k + 1$ bounded
# derivatives. The guidance scene ends in a penalty contact,
# $F_n = \max(0, k_c \delta + c \dot\delta)$ for penetration $\delta > 0$
# (`models/contact.py`): at the impact the contact force switches on with a
# jump ($c\dot\delta$) and a kink, so no extrapolation order helps across it,
# and a shift of the contact time by a fraction of a step turns into an O(1)
# difference of the contact force at the grid points right after contact
# (it is part of `magnetics.coil_force`, the total force on the coil; the
# worst port of each row is printed above). Before the impact the magnetic
# attraction is unstable (negative stiffness growing as $1/r^5$) and
# amplifies every error up to contact. Extrapolating the contact force with order 2 through
# the impact overshoots, which is why $k = 2$ can be worse there than
# $k = 1$. A few steps of a ladder on such a problem are not in an
# asymptotic range, so the fitted slopes are descriptive numbers, not
# orders of the method. The approach-only comparison (full mode) tests this
# explanation: if the impact is the cause, the orders come back towards
# $k + 1$ once it is left out (the two columns of the table above).
#
# **What the adaptive master buys.** Its step-doubling estimate bounds the
# *local* error of every step, and it spends small steps only where the
# estimate demands them (at the switch-on of the coil, where every signal
# starts from zero, and at contact: docs/numerics.md); elsewhere it takes
# the largest step. With `tolerance_control = "local"` (the row
# "adaptive gauss-seidel x1") the tolerance is a local bound, not a promise
# about the global error: the unstable approach and the impact amplify the
# local errors, so through contact the global error exceeds the tolerance
# (printed below as error / tolerance). It can also stop following the
# tolerance: where the step sits at its upper bound (most of the approach)
# the estimate is below every tolerance, a tighter tolerance changes nothing
# there, and the error made there is what the attraction amplifies
# (docs/numerics.md).
#
# The row "adaptive gauss-seidel x1 global" is the same master with
# `tolerance_control = "global"`: it reruns the scene with the local
# tolerance tightened tenfold and the largest step halved until two passes
# agree to within the tolerance (docs/numerics.md, "Global tolerance
# control"), so its error / tolerance should stay at or below 1, at the
# price of the passes (its wall time is the sum of them).
#
# Whether the adaptive master pays off is a question of where the
# difficulty sits. A fixed step must be small everywhere to be small at the
# impact; an adaptive step is small only there. On a smooth stretch a fixed
# step with a higher extrapolation order is hard to beat. The cell below
# prints, for each adaptive point, the cheapest fixed-step run of this
# ladder that is at least as accurate and the cost ratio, or that no step of
# the ladder is that accurate.

# %%
for label, ds in acc.items():
    print(f"=== {label} ===")
    rows = [
        (str(a), j)
        for a in ds["algorithm"].values
        if not is_adaptive(ds, a)
        for j in range(ds.sizes["macro_step"])
    ]
    for a in ds["algorithm"].values:
        if not is_adaptive(ds, a):
            continue
        r = ds.sel(algorithm=a)
        for j in range(ds.sizes["macro_step"]):
            e = float(r["error"][j])
            tol = float(r["tolerance"][j])
            wall, rhs = float(r["wall_time"][j]), float(r["rhs_evaluations"][j])
            line = (
                f"{a}, tol {tol:g}: error {e:.2e} (error / tolerance {e / tol:.2g}), "
                f"{int(r['macro_steps'][j])} steps ({int(r['rejected_steps'][j])} rejected), "
                f"mean step {float(r['mean_step'][j]) * 1e3:.3g} ms, {wall:.2f} s, {rhs:.0f} rhs evaluations"
            )
            good = [
                (float(ds["wall_time"].sel(algorithm=b)[i]), b, i)
                for b, i in rows
                if float(ds["error"].sel(algorithm=b)[i]) <= e
            ]
            if good:
                w, b, i = min(good)
                fb = ds.sel(algorithm=b).isel(macro_step=i)
                line += (
                    f"\n    cheapest fixed-step run at least as accurate: {b} at "
                    f"{float(fb['macro_step']) * 1e3:g} ms, error {float(fb['error']):.2e}, {w:.2f} s "
                    f"({w / wall:.2g}x the adaptive wall time, "
                    f"{float(fb['rhs_evaluations']) / rhs:.2g}x its rhs evaluations)"
                )
            else:
                best = min(rows, key=lambda bi: float(ds["error"].sel(algorithm=bi[0])[bi[1]]))
                fb = ds.sel(algorithm=best[0]).isel(macro_step=best[1])
                line += (
                    f"\n    no fixed-step run of the ladder is this accurate; the most accurate is {best[0]} at "
                    f"{float(fb['macro_step']) * 1e3:g} ms with error {float(fb['error']):.2e} "
                    f"in {float(fb['wall_time']):.2f} s"
                )
            print(line)

# %% [markdown]
# ## Conclusion
#
# The cell below sets the numbers of this run side by side: the fitted
# orders of the test system against $k + 1$; the fitted orders of the
# fixed-step algorithms on the guidance scene against the same $k + 1$, for
# each comparison; and the reference's own error against the smallest
# co-simulation error, which says whether the reference is accurate enough to
# judge the co-simulations (it is if the ratio is far below 1).
#
# What to conclude, as far as the printed numbers bear it out:
#
# * On the linear test system the master shows the textbook behaviour:
#   order $k + 1$ for Jacobi and Gauss-Seidel, Gauss-Seidel with the smaller
#   error constant. This is what the unit tests assert.
# * On the guidance scene through contact the fitted orders are those of a
#   non-smooth problem and do not follow $k + 1$; higher extrapolation does
#   not pay off across the impact. On the approach alone (full mode) they are
#   closer to $k + 1$. The fitted numbers describe a few runs of one
#   problem, not properties of the methods.
# * Whether the adaptive master pays off is counted in the last lines
#   below, per comparison: for how many tolerances no fixed-step run of the
#   ladder is as accurate, and for how many a fixed-step run is as accurate
#   at a lower cost (wall time, which depends on the machine's load, and
#   right-hand-side evaluations, which do not). Expect it to pay off through
#   contact, where the difficulty is local, more than on the smooth approach.
#
# The same comparison from the command line: `cosim accuracy guidance`
# (dataset, PNG and markdown table under `out/`); the numbers of the last
# benchmark run are in `benchmarks/results_numerics.md`.

# %%
dev = max(abs(lin_order[alg, k] - (k + 1)) for alg in ALGORITHMS for k in ORDERS_K)
print(
    f"test system: largest deviation of a fitted order from k + 1: {dev:.2f} "
    f"(steps {', '.join(f'{h * 1e3:g}' for h in LINEAR_STEPS)} ms)"
)
for label, ds in acc.items():
    settings = json.loads(ds.attrs["specs"])
    parts = []
    for a in ds["algorithm"].values:
        if is_adaptive(ds, a):
            continue
        k = int(settings[str(a)].get("extrapolation", 0))
        parts.append(f"{a} {float(ds['order'].sel(algorithm=a)):.2f} (k + 1 = {k + 1})")
    print(f"guidance, {label} (0 to {ds.attrs['stop_time'] * 1e3:g} ms), fitted orders: " + "; ".join(parts))
    smallest = float(ds["error"].min())
    print(
        f"    reference's own error {float(ds['reference_error']):.1e}, smallest co-simulation error "
        f"{smallest:.1e}: ratio {float(ds['reference_error']) / smallest:.1e}"
    )
    fixed = ds.sel(algorithm=[a for a in ds["algorithm"].values if not is_adaptive(ds, a)])
    for a in ds["algorithm"].values:
        if not is_adaptive(ds, a):
            continue
        r = ds.sel(algorithm=a)
        unmatched = faster = fewer = 0
        for j in range(ds.sizes["macro_step"]):
            ok = fixed["error"].values <= float(r["error"][j])
            unmatched += not ok.any()
            faster += bool((ok & (fixed["wall_time"].values < float(r["wall_time"][j]))).any())
            fewer += bool((ok & (fixed["rhs_evaluations"].values < float(r["rhs_evaluations"][j]))).any())
        print(
            f"    {a}: of {ds.sizes['macro_step']} tolerances, {unmatched} reach an error no fixed-step run "
            f"of the ladder reaches; for {faster} a fixed-step run is as accurate in less wall time, "
            f"for {fewer} with fewer rhs evaluations"
        )
