"""Benchmark of the guidance scene: our master vs. a plain FMPy loop vs. CasADi.

Three ways of computing the same trajectory, run side by side in one process:

1. **master**: :func:`cosim.scenario.simulate` on an assembly of the bundled
   ``guidance`` scene (what :func:`cosim.run` does minus scene loading, the FMU
   cache look-up and the dataset).
2. **plain FMPy**: a hand-written loop over the same two FMUs with FMPy's
   ``FMU3Model`` and ``fmpy.sundials.CVodeSolver`` (one per FMU, reinitialised
   every macro step), the same macro step, the same Gauss-Seidel order (coil,
   then finger) and the same tolerance; the magnetic force comes from the same
   native CasADi function.  No cosim master or unit object is used.
3. **CasADi**: one monolithic ODE built from the same block functions
   (``block.function`` of the coil and the finger, rebuilt with the scene's
   parameter values) and the magnetic function, integrated by CasADi's
   ``cvodes`` with outputs on the macro-step grid.  No coupling error: this is
   both the speed and the accuracy reference.

Only the simulations are timed (best of ``--repeat``); FMU builds, extraction,
assembly and the construction of CasADi functions are not.

Usage::

    .venv/bin/python benchmarks/bench_guidance.py [--repeat N] [--stop-time T]
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import datetime
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv

from cosim import results, scenario
from cosim import scene as scene_mod
from cosim.adapters import CasadiUnit
from cosim_models import coil as coil_model
from cosim_models import finger as finger_model

SCENE = "guidance"
HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results_guidance.md"

# SUNDIALS counters (FMPy leaves their prototypes undeclared)
for _fn in ("CVodeGetNumRhsEvals", "CVodeGetNumLinRhsEvals", "CVodeGetNumSteps"):
    getattr(_cv.sundials_cvode, _fn).argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]
    getattr(_cv.sundials_cvode, _fn).restype = ctypes.c_int


def _cvode_counter(solver: CVodeSolver, name: str) -> int:
    n = ctypes.c_long()
    getattr(_cv.sundials_cvode, name)(solver.cvode_mem, ctypes.byref(n))
    return int(n.value)


# --------------------------------------------------------------------------- setup (untimed)


@dataclass
class Setup:
    """Everything the three runs need, built once and not timed."""

    scene: scene_mod.Scene
    assembly: scenario.Assembly
    settings: Any  # cosim.master.MasterSettings with the benchmark's stop time
    rtol: float
    n_steps: int
    grid: np.ndarray  # macro-step grid t_0 .. t_N [s]
    magnetics: ca.Function  # the native magnetic function (u[20] -> y[26])
    mag_in: dict[str, slice]  # input port -> slice of the magnetic function's input
    mag_out: dict[str, slice]  # output port -> slice of its output
    target_values: np.ndarray  # position, axis, velocity, moment of the fixed magnet
    coil_block: Any
    finger_block: Any
    finger_x0: np.ndarray
    pressure: float  # [Pa]
    voltage: float  # [V]
    fmu_paths: dict[str, Path]


def make_setup(stop_time: float | None) -> Setup:
    sc = scene_mod.load(SCENE)
    assembly = scenario.assemble(sc)  # builds or reuses the FMUs in fmus/ (cache warm-up)
    settings = dataclasses.replace(assembly.settings)
    if stop_time is not None:
        settings.stop_time = float(stop_time)
    n_steps = int(round((settings.stop_time - settings.start_time) / settings.step))
    grid = settings.start_time + settings.step * np.arange(n_steps + 1)

    mag_unit = next(u for u in assembly.units if isinstance(u, CasadiUnit))
    mag_in = {name: p.slice for name, p in mag_unit.inputs.items()}
    mag_out = {name: p.slice for name, p in mag_unit.outputs_.items()}
    target = assembly.initial["target"]
    target_values = np.concatenate([target["position"], target["axis"], np.zeros(3), target["moment"]])

    # rebuild the blocks exactly as scenario.assemble does
    parts, psets = sc.parts, assembly.parameter_sets
    fpset = psets["finger"]
    n = int(round(fpset.values["segments"]))
    tip_mass = sum(
        psets[c].values["mass"] for c, cp in parts.items() if cp["type"] == "coil" and cp["mount"] == "finger"
    )
    finger_block = finger_model.block(scenario._finger_values(sc, "finger", fpset, tip_mass), n)
    pressure = float(parts["finger"]["pressure"])
    if parts["finger"]["initial"] == "equilibrium":
        finger_x0 = scenario.finger_equilibrium(finger_block, n, pressure)
    else:
        finger_x0 = np.zeros(4 * n)
    coil_block = coil_model.block(psets["coil"].values, thermal=parts["coil"]["thermal"])
    # the rebuilt blocks must carry the parameters and initial states the master's FMU units use
    by_name = {u.name: u for u in assembly.units}
    for name, blk, x0 in (("finger", finger_block, finger_x0), ("coil", coil_block, None)):
        unit = by_name[name]
        values = dict(zip(blk.names("params"), blk.p0, strict=True))
        if getattr(unit, "params", values) != values:
            raise SystemExit(f"benchmark out of date: rebuilt {name} parameters differ from the master's unit")
        if x0 is not None and not np.array_equal(getattr(unit, "x0", x0), x0):
            raise SystemExit(f"benchmark out of date: rebuilt {name} initial states differ from the master's unit")

    if tuple(settings.order) != ("coil", "finger") or settings.algorithm != "gauss-seidel":
        raise SystemExit(f"the plain loop is written for Gauss-Seidel coil -> finger, scene has {settings}")
    return Setup(
        scene=sc,
        assembly=assembly,
        settings=settings,
        rtol=float(sc.master["rtol"]),
        n_steps=n_steps,
        grid=grid,
        magnetics=mag_unit.function,
        mag_in=mag_in,
        mag_out=mag_out,
        target_values=target_values,
        coil_block=coil_block,
        finger_block=finger_block,
        finger_x0=finger_x0,
        pressure=pressure,
        voltage=float(parts["coil"]["voltage"]),
        fmu_paths={name: f.path for name, f in assembly.fmus.items()},
    )


@dataclass
class RunResult:
    time: np.ndarray
    tip: np.ndarray  # (time, 3) [m]
    gap: np.ndarray  # (time,) [m]
    wall: float  # [s]
    stats: dict[str, int]
    status: str = "ok"

    @property
    def contact_time(self) -> float:
        return results.contact_time(self.time, self.gap)


# --------------------------------------------------------------------------- 1. our master


def run_master(s: Setup, settings: Any | None = None) -> RunResult:
    settings = settings or s.settings
    wall0 = time.perf_counter()
    res = scenario.simulate(s.assembly, settings)
    wall = time.perf_counter() - wall0
    return RunResult(
        time=res.time,
        tip=res.outputs["finger.tip_position"],
        gap=res.outputs["magnetics.gap_coil_target"][:, 0],
        wall=wall,
        stats=dict(res.stats),
        status=res.status if not res.message else f"{res.status}: {res.message}",
    )


# --------------------------------------------------------------------------- 2. plain FMPy loop


@dataclass
class PlainFmu:
    name: str
    md: Any
    unzipdir: str
    vr: dict[str, int]
    params: dict[str, float]
    x0: np.ndarray | None


def plain_fmus(s: Setup, tmp: str) -> dict[str, PlainFmu]:
    out = {}
    for name, blk, x0 in (("coil", s.coil_block, None), ("finger", s.finger_block, s.finger_x0)):
        path = s.fmu_paths[name]
        md = read_model_description(str(path))
        unzipdir = extract(str(path), unzipdir=str(Path(tmp) / name))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        # the FMU's parameter start values, replaced by the scene's values (as the adapter does)
        params = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
        scene_values = dict(zip(blk.names("params"), blk.p0, strict=True))
        if set(scene_values) - set(params):
            raise SystemExit(f"{path.name} lacks parameters {sorted(set(scene_values) - set(params))}")
        params.update(scene_values)
        out[name] = PlainFmu(name, md, unzipdir, vr, params, x0)
    return out


def _start(f: PlainFmu, rtol: float, t0: float) -> tuple[FMU3Model, CVodeSolver]:
    """Instantiate and initialise one FMU as the adapter does; a CVODE solver on it."""
    fmu = FMU3Model(
        guid=f.md.guid,
        unzipDirectory=f.unzipdir,
        modelIdentifier=f.md.modelExchange.modelIdentifier,
        instanceName=f.name,
    )
    fmu.instantiate()
    fmu.setFloat64([f.vr[n] for n in f.params], list(f.params.values()))
    fmu.enterInitializationMode(startTime=t0)
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    fmu.setTime(t0)
    nx = len(f.md.derivatives)
    if f.x0 is not None:
        fmu.setContinuousStates((ctypes.c_double * nx)(*f.x0), nx)

    class NoInput:
        def apply(self, t: float) -> None:
            pass

    solver = CVodeSolver(
        nx=nx,
        nz=0,
        get_x=fmu.getContinuousStates,
        set_x=fmu.setContinuousStates,
        get_dx=fmu.getContinuousStateDerivatives,
        get_z=lambda z, nz: None,
        get_nominals=fmu.getNominalsOfContinuousStates,
        set_time=fmu.setTime,
        input=NoInput(),
        startTime=t0,
        relativeTolerance=rtol,
        maxNumSteps=20000,
    )
    return fmu, solver


def run_plain(s: Setup, fmus: dict[str, PlainFmu], n_steps: int | None = None) -> RunResult:
    n_steps = s.n_steps if n_steps is None else n_steps
    h, t0 = s.settings.step, s.settings.start_time
    cf, ff = fmus["coil"], fmus["finger"]
    vr_voltage = [cf.vr["voltage"]]
    vr_moment = [cf.vr["moment"]]
    vr_pressure = [ff.vr["pressure"]]
    vr_load = [ff.vr[f"{q}_{c}"] for q in ("force", "torque") for c in "xyz"]
    vr_tip = [ff.vr[f"{q}_{c}"] for q in ("tip_position", "tip_axis", "tip_velocity") for c in "xyz"]
    mag = s.magnetics
    i_tip = slice(s.mag_in["coil_position"].start, s.mag_in["coil_velocity"].stop)  # position, axis, velocity
    i_moment = s.mag_in["coil_moment"].start
    o_force, o_torque, o_gap = s.mag_out["coil_force"], s.mag_out["coil_torque"], s.mag_out["gap_coil_target"].start

    tip = np.empty((n_steps + 1, 3))
    gap = np.empty(n_steps + 1)
    rhs = jac_rhs = steps = 0

    wall0 = time.perf_counter()
    coil, coil_solver = _start(cf, s.rtol, t0)
    finger, finger_solver = _start(ff, s.rtol, t0)
    try:
        coil.setFloat64(vr_voltage, [s.voltage])
        finger.setFloat64(vr_pressure, [s.pressure])
        u = np.zeros(mag.size1_in(0))
        u[s.mag_in["target_position"].start :] = s.target_values
        u[i_tip] = finger.getFloat64(vr_tip)
        u[i_moment] = coil.getFloat64(vr_moment)[0]
        y = np.asarray(mag(u)).ravel()
        finger.setFloat64(vr_load, [*y[o_force], *y[o_torque]])
        tip[0], gap[0] = u[0:3], y[o_gap]
        for k in range(n_steps):
            t, t_next = t0 + k * h, t0 + (k + 1) * h
            # coil: t -> t + h with the voltage held
            coil_solver.reset(t)
            coil_solver.step(t, t_next)
            coil.setTime(t_next)
            u[i_moment] = coil.getFloat64(vr_moment)[0]
            # magnetic load from the new coil moment and the finger at t (Gauss-Seidel)
            y = np.asarray(mag(u)).ravel()
            finger.setFloat64(vr_load, [*y[o_force], *y[o_torque]])
            # finger: t -> t + h with the load held
            finger_solver.reset(t)
            finger_solver.step(t, t_next)
            finger.setTime(t_next)
            u[i_tip] = finger.getFloat64(vr_tip)
            y = np.asarray(mag(u)).ravel()
            tip[k + 1], gap[k + 1] = u[0:3], y[o_gap]
            for solver in (coil_solver, finger_solver):
                rhs += _cvode_counter(solver, "CVodeGetNumRhsEvals")
                jac_rhs += _cvode_counter(solver, "CVodeGetNumLinRhsEvals")
                steps += _cvode_counter(solver, "CVodeGetNumSteps")
    finally:
        for fmu in (coil, finger):
            fmu.terminate()
            fmu.freeInstance()
    wall = time.perf_counter() - wall0
    stats = {"macro_steps": n_steps, "rhs_evaluations": rhs, "jacobian_rhs_evaluations": jac_rhs, "integrator_steps": steps}
    return RunResult(t0 + h * np.arange(n_steps + 1), tip, gap, wall, stats)


# --------------------------------------------------------------------------- 3. monolithic CasADi


@dataclass
class Reference:
    integrator: ca.Function
    post: ca.Function  # states (n_x, N + 1) -> tip (3, N + 1), gap (1, N + 1)
    x0: np.ndarray


def make_reference(s: Setup, reltol: float, abstol: float) -> Reference:
    """The whole scene as one ODE from the blocks' own functions; integrator built here (untimed)."""
    cb, fb = s.coil_block, s.finger_block
    nxc, nxf = len(cb.states), len(fb.states)
    x = ca.MX.sym("x", nxc + nxf)
    xc, xf = x[:nxc], x[nxc:]
    pc, pf = ca.DM(cb.p0), ca.DM(fb.p0)
    xdot_c, y_c = cb.function(xc, ca.DM([s.voltage]), pc)
    moment = y_c[cb.names("outputs").index("moment")]
    # the finger's outputs (tip pose and velocity) do not depend on its inputs
    _, y_f = fb.function(xf, ca.DM.zeros(len(fb.inputs)), pf)
    u = ca.vertcat(y_f[0:9], moment, ca.DM(s.target_values))
    y_m = s.magnetics(u)
    load = ca.vertcat(y_m[s.mag_out["coil_force"]], y_m[s.mag_out["coil_torque"]])
    xdot_f, _ = fb.function(xf, ca.vertcat(s.pressure, load), pf)
    ode = ca.vertcat(xdot_c, xdot_f)
    integ = ca.integrator(
        "I", "cvodes", {"x": x, "ode": ode}, float(s.grid[0]), s.grid.tolist(), {"reltol": reltol, "abstol": abstol}
    )
    post = ca.Function("post", [x], [y_f[0:3], y_m[s.mag_out["gap_coil_target"]]]).map(len(s.grid))
    x0 = np.concatenate([np.asarray(cb.x0, dtype=float), s.finger_x0])
    return Reference(integ, post, x0)


def run_reference(s: Setup, ref: Reference) -> RunResult:
    wall0 = time.perf_counter()
    xs = ref.integrator(x0=ref.x0)["xf"]
    tip, gap = ref.post(xs)
    wall = time.perf_counter() - wall0
    st = ref.integrator.stats()
    stats = {
        "macro_steps": 0,
        "rhs_evaluations": int(st["nfevals"]),
        "jacobian_evaluations": int(st["n_call_jacF"]),
        "integrator_steps": int(st["nsteps"]),
    }
    return RunResult(s.grid.copy(), np.asarray(tip).T, np.asarray(gap).ravel(), wall, stats)


# --------------------------------------------------------------------------- driver


def best_of(repeat: int, fn: Callable[[], RunResult]) -> tuple[RunResult, list[float]]:
    runs = [fn() for _ in range(repeat)]
    walls = [r.wall for r in runs]
    return min(runs, key=lambda r: r.wall), walls


def max_tip_diff(a: RunResult, b: RunResult, until: float | None = None) -> float:
    """max_t |tip_a(t) - tip_b(t)| [m] on the common grid, optionally for t < until."""
    if a.time.shape != b.time.shape or np.max(np.abs(a.time - b.time)) > 1e-12:
        raise ValueError("results are not on the same time grid")
    d = np.linalg.norm(a.tip - b.tip, axis=1)
    if until is not None and np.isfinite(until):
        d = d[a.time < until]
    return float(d.max()) if d.size else float("nan")


def fmt_time(t: float) -> str:
    return "no contact" if not np.isfinite(t) else f"{t * 1e3:.3f} ms"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="timed runs per method, the best is reported (default 3)")
    ap.add_argument("--stop-time", type=float, default=None, help="stop time [s] (default: the scene's)")
    ap.add_argument("--output", type=Path, default=RESULTS, help=f"markdown output (default {RESULTS.name})")
    ap.add_argument("--no-tight-check", action="store_true", help="skip the untimed rtol 1e-10 check of the CasADi reference")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.stop_time is not None and not args.stop_time > 0:
        ap.error("--stop-time must be positive")

    t_setup = time.perf_counter()
    s = make_setup(args.stop_time)
    h, rtol = s.settings.step, s.rtol
    abstol = rtol  # FMPy's CVodeSolver: abstol = rtol * nominal, and the FMUs' nominals are 1
    ref = make_reference(s, rtol, abstol)
    print(
        f"setup {time.perf_counter() - t_setup:.1f} s: scene '{SCENE}', Gauss-Seidel {' -> '.join(s.settings.order)}, "
        f"h = {h * 1e3:g} ms, stop {s.settings.stop_time:g} s ({s.n_steps} macro steps), rtol {rtol:g}, "
        f"FMUs {', '.join(p.name for p in s.fmu_paths.values())}",
        file=sys.stderr,
    )

    with tempfile.TemporaryDirectory(prefix="bench-guidance-") as tmp:
        fmus = plain_fmus(s, tmp)
        # untimed warm-up (shared libraries, page cache) with a few macro steps
        warm = dataclasses.replace(s.settings, stop_time=s.settings.start_time + 20 * h)
        run_master(s, warm)
        run_plain(s, fmus, 20)
        master, master_walls = best_of(args.repeat, lambda: run_master(s))
        print(f"master      {', '.join(f'{w:.3f}' for w in master_walls)} s", file=sys.stderr)
        plain, plain_walls = best_of(args.repeat, lambda: run_plain(s, fmus))
        print(f"plain FMPy  {', '.join(f'{w:.3f}' for w in plain_walls)} s", file=sys.stderr)
    casadi, casadi_walls = best_of(args.repeat, lambda: run_reference(s, ref))
    print(f"CasADi      {', '.join(f'{w:.3f}' for w in casadi_walls)} s", file=sys.stderr)
    if master.status != "ok":
        print(f"warning: master run {master.status}", file=sys.stderr)

    tight_diff = float("nan")
    tight_contact = float("nan")
    if not args.no_tight_check:
        tight = run_reference(s, make_reference(s, 1e-10, 1e-12))
        tight_diff, tight_contact = max_tip_diff(casadi, tight), tight.contact_time

    rows = [
        ("1. master (`scenario.simulate`)", master),
        ("2. plain FMPy loop", plain),
        ("3. CasADi cvodes, monolithic", casadi),
    ]
    contact_ref = casadi.contact_time
    lines = [
        f"| run | wall time [s] (best of {args.repeat}) | master / run | macro steps | rhs evaluations | "
        "integrator steps | contact_time | Δ contact_time vs 3 | max \\|Δ tip\\| vs 3 [mm] | "
        "max \\|Δ tip\\| vs 3 before contact [mm] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, r in rows:
        is_ref = r is casadi
        rhs = r.stats["rhs_evaluations"]
        rhs_txt = f"{rhs}" + (f" (+{r.stats['jacobian_rhs_evaluations']} for Jacobians)" if "jacobian_rhs_evaluations" in r.stats else "")
        if "jacobian_evaluations" in r.stats:
            rhs_txt += f" (+{r.stats['jacobian_evaluations']} AD Jacobians)"
        dct = r.contact_time - contact_ref
        lines.append(
            f"| {label} | {r.wall:.3f} | {master.wall / r.wall:.2f} | {r.stats['macro_steps'] or '–'} | {rhs_txt} | "
            f"{r.stats['integrator_steps']} | {fmt_time(r.contact_time)} | "
            f"{'–' if is_ref else f'{dct * 1e3:+.3f} ms'} | "
            f"{'–' if is_ref else f'{max_tip_diff(r, casadi) * 1e3:.4f}'} | "
            f"{'–' if is_ref else f'{max_tip_diff(r, casadi, min(r.contact_time, contact_ref)) * 1e3:.4f}'} |"
        )
    table = "\n".join(lines)
    summary = (
        f"master / plain FMPy = **{master.wall / plain.wall:.2f}**, master / CasADi = **{master.wall / casadi.wall:.2f}** "
        f"(plain FMPy / CasADi = {plain.wall / casadi.wall:.2f}); "
        f"max |tip(1) - tip(2)| = {max_tip_diff(master, plain) * 1e3:.2e} mm."
    )
    check = (
        ""
        if args.no_tight_check
        else f"CasADi reference check: rtol 1e-6 vs rtol 1e-10 (abstol 1e-12): max |Δ tip| = {tight_diff * 1e3:.2e} mm, "
        f"contact_time {fmt_time(tight_contact)} (Δ {(contact_ref - tight_contact) * 1e3:+.2e} ms)."
    )
    print()
    print(table)
    print()
    print(summary)
    if check:
        print(check)

    import cosim

    header = [
        "# Benchmark: guidance scene",
        "",
        f"Generated by `benchmarks/bench_guidance.py` on {datetime.datetime.now().isoformat(timespec='seconds')}"
        f" ({platform.node()}, {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"cosim {cosim.__version__}, CasADi {ca.__version__}, FMPy {fmpy.__version__}).",
        "",
        f"Scene `{SCENE}`: Gauss-Seidel {' → '.join(s.settings.order)}, macro step {h * 1e3:g} ms, "
        f"stop time {s.settings.stop_time:g} s ({s.n_steps} macro steps), rtol {rtol:g} "
        f"(abstol {abstol:g} for CasADi = FMPy's rtol × nominal). "
        f"FMUs: {', '.join(f'`{p.name}`' for p in s.fmu_paths.values())}. "
        f"Wall time of the simulation only (best of {args.repeat}; all runs: master "
        f"{', '.join(f'{w:.3f}' for w in master_walls)} s, plain FMPy {', '.join(f'{w:.3f}' for w in plain_walls)} s, "
        f"CasADi {', '.join(f'{w:.3f}' for w in casadi_walls)} s).",
        "",
        "rhs evaluations: CVODE's `CVodeGetNumRhsEvals` summed over the macro steps and FMUs (the master's "
        "`rhs_evaluations` statistic); the finite-difference Jacobian evaluations of FMPy's dense CVODE are extra "
        "and shown in brackets for the plain loop (the master does not count them). CasADi uses exact AD Jacobians.",
        "",
    ]
    text = "\n".join(header) + "\n" + table + "\n\n" + summary + "\n" + (f"\n{check}\n" if check else "")
    args.output.write_text(text)
    print(f"\nwritten {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
