"""Benchmark of the guidance scene: our master vs. a plain FMPy loop vs. CasADi.

Three ways of computing the same trajectory, run side by side in one process:

1. **master**: :func:`cosim.assembly.builder.simulate` on an assembly of the bundled
   ``guidance`` scene (what :func:`cosim.run` does, minus loading the scene,
   looking up the FMU cache and building the dataset).
2. **plain FMPy**: a hand-written loop over the same two FMUs with FMPy's
   ``FMU3Model`` and ``fmpy.sundials.CVodeSolver`` (one per FMU, reinitialised
   every macro step), the same macro step, the same Gauss-Seidel order (coil,
   then finger) and the same tolerance; the magnetic load comes from the same
   native CasADi function.  No cosim master or unit object takes part.
3. **CasADi**: one monolithic ODE built from the same block functions
   (``block.function`` of the coil and the finger, rebuilt with the scene's
   parameter values) and the magnetic function, integrated by CasADi's
   ``cvodes`` with outputs on the macro-step grid.  It has no coupling error,
   so it is both the speed and the accuracy reference.

Only the simulations are timed, best of ``--repeat`` (the repeats of the three
runs are interleaved, so that a load change on the machine hits all three);
FMU builds, extraction, assembly and the construction of the CasADi functions
are not timed.  The table is printed and written to ``results_guidance.md``.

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import fmpy
import numpy as np
from cosim_models import coil as coil_model
from cosim_models import finger as finger_model
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv

import cosim
from cosim.assembly import builder, results
from cosim.config import scene as scene_mod
from cosim.master import MasterSettings
from cosim.parts import finger as finger_part
from cosim.units import CasadiUnit, FmuModelExchangeUnit

SCENE = "guidance"
RESULTS = Path(__file__).resolve().parent / "results_guidance.md"
WARMUP_STEPS = 20

# SUNDIALS counters (FMPy declares no prototypes for them)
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
    """Everything the three runs need, built once, not timed."""

    scene: scene_mod.Scene
    assembly: builder.Assembly
    settings: MasterSettings  # the scene's, with the benchmark's stop time
    rtol: float
    n_steps: int
    grid: np.ndarray  # macro-step grid t_0 .. t_N [s]
    magnetics: ca.Function  # the native magnetic function u[20] -> y[26]
    mag_in: dict[str, slice]  # input port -> slice of the magnetic function's input
    mag_out: dict[str, slice]  # output port -> slice of its output
    target_values: np.ndarray  # position, axis, velocity, moment of the fixed magnet
    coil_block: Any
    finger_block: Any
    finger_x0: np.ndarray
    pressure: float  # [Pa]
    voltage: float  # [V]
    fmu_paths: dict[str, Path]
    integrator: str  # what the master's FMU units integrate with


def make_setup(stop_time: float | None) -> Setup:
    sc = scene_mod.load(SCENE)
    assembly = builder.assemble(sc)  # builds the FMUs, or reuses them from fmus/
    settings = dataclasses.replace(assembly.settings)
    if settings.algorithm == "auto":  # the scene's default is monolithic; this compares co-simulations
        settings.algorithm = "gauss-seidel"
    if stop_time is not None:
        settings.stop_time = float(stop_time)
    n_steps = int(round((settings.stop_time - settings.start_time) / settings.step))
    if n_steps < 1:
        raise SystemExit(f"stop time {settings.stop_time} s is shorter than one macro step")
    grid = settings.start_time + settings.step * np.arange(n_steps + 1)
    if tuple(settings.order) != ("coil", "finger") or settings.algorithm != "gauss-seidel":
        raise SystemExit(
            f"the plain loop is written for Gauss-Seidel coil -> finger; the scene has {settings}"
        )

    mag_unit = next(u for u in assembly.units if isinstance(u, CasadiUnit))
    target = assembly.initial["target"]
    target_values = np.concatenate([target["position"], target["axis"], np.zeros(3), target["moment"]])

    # the blocks with the scene's parameter values, rebuilt as builder.assemble does
    parts, psets = sc.parts, assembly.parameter_sets
    fpset = psets["finger"]
    n = int(round(fpset.values["segments"]))
    tip_mass = sum(
        psets[c].values["mass"] for c, cp in parts.items() if cp["type"] == "coil" and cp["mount"] == "finger"
    )
    finger_block = finger_model.block(finger_part.scene_values(sc, "finger", fpset.values, tip_mass), n)
    pressure = float(parts["finger"]["pressure"])
    if parts["finger"]["initial"] == "equilibrium":
        finger_x0 = finger_part.equilibrium(finger_block, n, pressure)
    else:
        finger_x0 = np.zeros(4 * n)
    coil_block = coil_model.block(psets["coil"].values, thermal=parts["coil"]["thermal"])

    # the rebuilt blocks must carry the parameters and initial states of the master's FMU units
    units = {u.name: u for u in assembly.units}
    for name, blk, x0 in (("finger", finger_block, finger_x0), ("coil", coil_block, None)):
        unit = units[name]
        assert isinstance(unit, FmuModelExchangeUnit)
        values = dict(zip(blk.names("params"), blk.p0, strict=True))
        if any(unit.params.get(k) != v for k, v in values.items()):
            raise SystemExit(f"benchmark out of date: the rebuilt {name} parameters differ from the master's")
        if x0 is not None and (unit.x0 is None or not np.array_equal(unit.x0, x0)):
            raise SystemExit(
                f"benchmark out of date: the rebuilt {name} initial states differ from the master's"
            )
    integrators = {str(getattr(units[n], "integrator", "cvode")) for n in ("coil", "finger")}

    return Setup(
        scene=sc,
        assembly=assembly,
        settings=settings,
        rtol=float(sc.master["rtol"]),
        n_steps=n_steps,
        grid=grid,
        magnetics=mag_unit.function,
        mag_in={name: p.slice for name, p in mag_unit.inputs.items()},
        mag_out={name: p.slice for name, p in mag_unit.outputs_.items()},
        target_values=target_values,
        coil_block=coil_block,
        finger_block=finger_block,
        finger_x0=finger_x0,
        pressure=pressure,
        voltage=float(parts["coil"]["voltage"]),
        fmu_paths={name: f.path for name, f in assembly.fmus.items()},
        integrator="/".join(sorted(integrators)),
    )


@dataclass
class RunResult:
    time: np.ndarray
    tip: np.ndarray  # (time, 3) [m]
    gap: np.ndarray  # (time,) [m]
    wall: float  # [s]
    rhs: int  # right-hand-side evaluations of the integrators (no Jacobian evaluations)
    steps: int  # integrator steps
    macro_steps: int = 0
    jacobians: str = ""  # how the Jacobians were evaluated
    status: str = "ok"
    extra: dict[str, int] = dataclasses.field(default_factory=dict)

    @property
    def contact_time(self) -> float:
        return results.contact_time(self.time, self.gap)


# --------------------------------------------------------------------------- 1. our master


def run_master(s: Setup, settings: MasterSettings | None = None) -> RunResult:
    wall0 = time.perf_counter()
    res = builder.simulate(s.assembly, settings or s.settings)
    wall = time.perf_counter() - wall0
    report = s.scene.report or {}
    a, b = report.get("contact_pair", ("coil", "target"))
    fmu_units = [u for u in s.assembly.units if isinstance(u, FmuModelExchangeUnit)]
    return RunResult(
        time=res.time,
        tip=res.outputs[report.get("tip", "finger.tip_position")],
        gap=res.outputs[f"magnetics.gap_{a}_{b}"][:, 0],
        wall=wall,
        # the FMU units' own counters (reset by every run); the master's "rhs_evaluations"
        # statistic also counts the magnetic unit's evaluations, see extra
        rhs=sum(u.stats.rhs_evaluations for u in fmu_units),
        steps=sum(u.stats.integrator_steps for u in fmu_units),
        macro_steps=int(res.stats["macro_steps"]),
        jacobians="not counted",
        status=res.status if not res.message else f"{res.status}: {res.message}",
        extra={
            f"master stat {k}": int(v)
            for k, v in res.stats.items()
            if isinstance(v, (int, float)) and np.isfinite(v)
        },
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
    """Read and extract the two FMUs (untimed)."""
    out = {}
    for name, blk, x0 in (("coil", s.coil_block, None), ("finger", s.finger_block, s.finger_x0)):
        path = s.fmu_paths[name]
        md = read_model_description(str(path))
        unzipdir = extract(str(path), unzipdir=str(Path(tmp) / name))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        # the FMU's parameter start values, replaced by the scene's values (as the adapter does)
        params = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
        scene_values = dict(zip(blk.names("params"), blk.p0, strict=True))
        missing = sorted(set(scene_values) - set(params))
        if missing:
            raise SystemExit(f"{path.name} lacks the parameters {missing}")
        params.update(scene_values)
        out[name] = PlainFmu(name, md, unzipdir, vr, params, x0)
    return out


class _NoInput:
    def apply(self, t: float) -> None:
        pass


def _start(f: PlainFmu, rtol: float, t0: float) -> tuple[FMU3Model, CVodeSolver]:
    """Instantiate and initialise one FMU as the adapter does, and a CVODE solver on it."""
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
    solver = CVodeSolver(
        nx=nx,
        nz=0,
        get_x=fmu.getContinuousStates,
        set_x=fmu.setContinuousStates,
        get_dx=fmu.getContinuousStateDerivatives,
        get_z=lambda z, nz: None,
        get_nominals=fmu.getNominalsOfContinuousStates,
        set_time=fmu.setTime,
        input=_NoInput(),
        startTime=t0,
        relativeTolerance=rtol,
        maxNumSteps=20000,
    )
    return fmu, solver


def run_plain(s: Setup, fmus: dict[str, PlainFmu], n_steps: int | None = None) -> RunResult:
    n_steps = s.n_steps if n_steps is None else n_steps
    h, t0 = s.settings.step, s.settings.start_time
    cf, ff = fmus["coil"], fmus["finger"]
    vr_voltage, vr_moment, vr_pressure = [cf.vr["voltage"]], [cf.vr["moment"]], [ff.vr["pressure"]]
    vr_load = [ff.vr[f"{q}_{c}"] for q in ("force", "torque") for c in "xyz"]
    vr_tip = [ff.vr[f"{q}_{c}"] for q in ("tip_position", "tip_axis", "tip_velocity") for c in "xyz"]
    mag = s.magnetics
    i_tip = slice(s.mag_in["coil_position"].start, s.mag_in["coil_velocity"].stop)
    i_moment = s.mag_in["coil_moment"].start
    i_target = slice(s.mag_in["target_position"].start, s.mag_in["target_moment"].stop)
    o_force, o_torque = s.mag_out["coil_force"], s.mag_out["coil_torque"]
    o_gap = s.mag_out["gap_coil_target"].start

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
        u[i_target] = s.target_values
        u[i_tip] = finger.getFloat64(vr_tip)
        u[i_moment] = coil.getFloat64(vr_moment)[0]
        y = np.asarray(mag(u)).ravel()
        finger.setFloat64(vr_load, [*y[o_force], *y[o_torque]])
        tip[0], gap[0] = u[0:3], y[o_gap]
        for k in range(n_steps):
            t, t_next = t0 + k * h, t0 + (k + 1) * h
            # coil: t -> t + h, voltage held
            coil_solver.reset(t)
            coil_solver.step(t, t_next)
            coil.setTime(t_next)
            u[i_moment] = coil.getFloat64(vr_moment)[0]
            # Gauss-Seidel: the finger's load from the new coil moment and the finger at t
            y = np.asarray(mag(u)).ravel()
            finger.setFloat64(vr_load, [*y[o_force], *y[o_torque]])
            # finger: t -> t + h, load held
            finger_solver.reset(t)
            finger_solver.step(t, t_next)
            finger.setTime(t_next)
            u[i_tip] = finger.getFloat64(vr_tip)
            y = np.asarray(mag(u)).ravel()
            tip[k + 1], gap[k + 1] = u[0:3], y[o_gap]
            for solver in (coil_solver, finger_solver):  # CVodeReInit resets the counters
                rhs += _cvode_counter(solver, "CVodeGetNumRhsEvals")
                jac_rhs += _cvode_counter(solver, "CVodeGetNumLinRhsEvals")
                steps += _cvode_counter(solver, "CVodeGetNumSteps")
    finally:
        for fmu in (coil, finger):
            fmu.terminate()
            fmu.freeInstance()
    wall = time.perf_counter() - wall0
    return RunResult(
        time=t0 + h * np.arange(n_steps + 1),
        tip=tip,
        gap=gap,
        wall=wall,
        rhs=rhs,
        steps=steps,
        macro_steps=n_steps,
        jacobians=f"{jac_rhs} extra rhs evaluations",
    )


# --------------------------------------------------------------------------- 3. monolithic CasADi


@dataclass
class Reference:
    integrator: ca.Function
    post: ca.Function  # states (n_x, N + 1) -> tip (3, N + 1), gap (1, N + 1)
    x0: np.ndarray
    reltol: float
    abstol: float


def make_reference(s: Setup, reltol: float, abstol: float) -> Reference:
    """The whole scene as one ODE of the blocks' own functions; the integrator is built here (untimed)."""
    cb, fb = s.coil_block, s.finger_block
    nxc, nxf = len(cb.states), len(fb.states)
    x = ca.MX.sym("x", nxc + nxf)
    xc, xf = x[:nxc], x[nxc:]
    pc, pf = ca.DM(cb.p0), ca.DM(fb.p0)
    xdot_c, y_c = cb.function(xc, ca.DM([s.voltage]), pc)
    moment = y_c[cb.names("outputs").index("moment")]
    # the finger's outputs (tip position, axis, velocity) do not depend on its inputs
    _, y_f = fb.function(xf, ca.DM.zeros(len(fb.inputs)), pf)
    u = ca.MX.zeros(s.magnetics.size1_in(0))
    u[s.mag_in["coil_position"].start : s.mag_in["coil_velocity"].stop] = y_f[0:9]
    u[s.mag_in["coil_moment"].start] = moment
    u[s.mag_in["target_position"].start : s.mag_in["target_moment"].stop] = ca.DM(s.target_values)
    y_m = s.magnetics(u)
    load = ca.vertcat(y_m[s.mag_out["coil_force"]], y_m[s.mag_out["coil_torque"]])
    xdot_f, _ = fb.function(xf, ca.vertcat(s.pressure, load), pf)
    integ = ca.integrator(
        "I",
        "cvodes",
        {"x": x, "ode": ca.vertcat(xdot_c, xdot_f)},
        float(s.grid[0]),
        s.grid.tolist(),
        {"reltol": reltol, "abstol": abstol},
    )
    post = ca.Function("post", [x], [y_f[0:3], y_m[s.mag_out["gap_coil_target"]]]).map(len(s.grid))
    x0 = np.concatenate([np.asarray(cb.x0, dtype=float), s.finger_x0])
    return Reference(integ, post, x0, reltol, abstol)


def run_reference(s: Setup, ref: Reference) -> RunResult:
    wall0 = time.perf_counter()
    xs = ref.integrator(x0=ref.x0)["xf"]
    tip, gap = ref.post(xs)
    wall = time.perf_counter() - wall0
    st = ref.integrator.stats()
    return RunResult(
        time=s.grid.copy(),
        tip=np.asarray(tip).T,
        gap=np.asarray(gap).ravel(),
        wall=wall,
        rhs=int(st["nfevals"]),
        steps=int(st["nsteps"]),
        jacobians=f"{int(st['n_call_jacF'])} exact (AD) Jacobians taking {st['t_wall_jacF']:.3f} s of the {wall:.3f} s",
    )


# --------------------------------------------------------------------------- comparison and report


def max_tip_diff(a: RunResult, b: RunResult, until: float = float("inf")) -> float:
    """max_t |tip_a(t) - tip_b(t)| [m] over the common grid (before ``until``)."""
    n = min(len(a.time), len(b.time))
    if np.max(np.abs(a.time[:n] - b.time[:n])) > 1e-12:
        raise ValueError("the results are not on the same time grid")
    d = np.linalg.norm(a.tip[:n] - b.tip[:n], axis=1)[a.time[:n] < until]
    return float(d.max()) if d.size else float("nan")


def _ms(t: float, signed: bool = False) -> str:
    if not np.isfinite(t):
        return "n/a (no contact)" if signed else "no contact"
    if signed:
        return f"{t * 1e3:+.3f} ms" if abs(t) >= 5e-7 else f"{t * 1e3:+.1e} ms"
    return f"{t * 1e3:.3f} ms"


def table(rows: list[tuple[str, RunResult]], master: RunResult, ref: RunResult, repeat: int) -> str:
    lines = [
        f"| run | wall time [s], best of {repeat} | master / run | macro steps | rhs evaluations "
        "| integrator steps | contact_time | contact_time − (3) | max \\|tip − tip(3)\\| [mm] "
        "| same, before contact [mm] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, r in rows:
        if r is ref:
            diffs = ["–", "–", "–"]
        else:
            contacts = [t for t in (r.contact_time, ref.contact_time) if np.isfinite(t)]
            before = min(contacts, default=float("inf"))
            diffs = [
                _ms(r.contact_time - ref.contact_time, signed=True),
                f"{max_tip_diff(r, ref) * 1e3:.4f}",
                f"{max_tip_diff(r, ref, before) * 1e3:.4f}",
            ]
        lines.append(
            f"| {label} | {r.wall:.3f} | {master.wall / r.wall:.2f} | {r.macro_steps or '–'} | {r.rhs} "
            f"| {r.steps} | {_ms(r.contact_time)} | {' | '.join(diffs)} |"
        )
    return "\n".join(lines)


def convergence(s: Setup, divisors: tuple[int, ...] = (1, 2, 4)) -> str:
    """The master's coupling error at shrinking macro steps, against a tight CasADi run (untimed)."""
    lines = [
        "| macro step [ms] | master wall time [s] | contact_time − CasADi | max \\|tip − tip(CasADi)\\| [mm] |",
        "|---:|---:|---:|---:|",
    ]
    start, stop = s.settings.start_time, s.settings.stop_time
    for d in divisors:
        h = s.settings.step / d
        n = int(round((stop - start) / h))
        sd = dataclasses.replace(
            s, settings=dataclasses.replace(s.settings, step=h), n_steps=n, grid=start + h * np.arange(n + 1)
        )
        m = run_master(sd)
        ref = run_reference(sd, make_reference(sd, 1e-10, 1e-12))
        lines.append(
            f"| {h * 1e3:g} | {m.wall:.3f} | {_ms(m.contact_time - ref.contact_time, signed=True)} "
            f"| {max_tip_diff(m, ref) * 1e3:.4f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description="Guidance scene: our master vs a plain FMPy loop vs monolithic CasADi.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--repeat", type=int, default=3, help="timed runs of each method; the best is reported (default 3)"
    )
    ap.add_argument("--stop-time", type=float, default=None, help="stop time [s] (default: the scene's)")
    ap.add_argument(
        "--output", type=Path, default=RESULTS, help=f"markdown file to write (default: {RESULTS.name})"
    )
    ap.add_argument(
        "--no-check",
        action="store_true",
        help="skip the untimed rtol 1e-10 run that checks the CasADi reference",
    )
    ap.add_argument(
        "--convergence",
        action="store_true",
        help="also run the master at h/2 and h/4 against a tight CasADi run (untimed, slower)",
    )
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.stop_time is not None and not args.stop_time > 0:
        ap.error("--stop-time must be positive")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    t_setup = time.perf_counter()
    s = make_setup(args.stop_time)
    h, rtol = s.settings.step, s.rtol
    if s.integrator != "cvode":
        log(f"warning: the master's FMU units integrate with '{s.integrator}', the plain loop with CVODE")
    with tempfile.TemporaryDirectory(prefix="bench-guidance-") as tmp:
        fmus = plain_fmus(s, tmp)
        # FMPy's CVodeSolver sets abstol = rtol * nominal; CasADi's cvodes takes one scalar abstol
        probe, probe_solver = _start(fmus["finger"], rtol, 0.0)
        abstols = set(probe_solver.npabstol.tolist())
        probe.terminate()
        probe.freeInstance()
        abstol = abstols.pop() if len(abstols) == 1 else rtol
        if abstols:
            log(f"warning: the FMU state nominals differ; CasADi uses abstol = {abstol:g}")
        ref_model = make_reference(s, rtol, abstol)
        log(
            f"setup {time.perf_counter() - t_setup:.1f} s (untimed): scene '{SCENE}', Gauss-Seidel "
            f"{' -> '.join(s.settings.order)}, h = {h * 1e3:g} ms, stop time {s.settings.stop_time:g} s "
            f"({s.n_steps} macro steps), rtol {rtol:g}, FMUs {', '.join(p.name for p in s.fmu_paths.values())}"
        )

        # untimed warm-up: shared libraries, page cache, first-call costs
        run_master(s, dataclasses.replace(s.settings, stop_time=s.settings.start_time + WARMUP_STEPS * h))
        run_plain(s, fmus, WARMUP_STEPS)

        runs: dict[str, list[RunResult]] = {"master": [], "plain": [], "casadi": []}
        for k in range(args.repeat):
            runs["master"].append(run_master(s))
            runs["plain"].append(run_plain(s, fmus))
            runs["casadi"].append(run_reference(s, ref_model))
            log(
                f"repeat {k + 1}/{args.repeat}: "
                + ", ".join(f"{n} {r[-1].wall:.3f} s" for n, r in runs.items())
            )
    best = {name: min(rs, key=lambda r: r.wall) for name, rs in runs.items()}
    master, plain, casadi = best["master"], best["plain"], best["casadi"]
    if master.status != "ok":
        log(f"warning: the master run {master.status}")

    check = ""
    if not args.no_check:
        tight = run_reference(s, make_reference(s, 1e-10, 1e-12))
        check = (
            f"Check of the reference (untimed): CasADi at rtol 1e-10, abstol 1e-12 differs from (3) by "
            f"max |Δ tip| = {max_tip_diff(casadi, tight) * 1e3:.1e} mm and "
            f"{_ms(casadi.contact_time - tight.contact_time, signed=True)} in contact_time, so (3) is "
            "accurate far beyond the coupling differences above."
        )

    rows = [
        ("(1) master, `builder.simulate`", master),
        ("(2) plain FMPy loop", plain),
        ("(3) CasADi `cvodes`, monolithic", casadi),
    ]
    tab = table(rows, master, casadi, args.repeat)
    summary = (
        f"**master / plain FMPy = {master.wall / plain.wall:.2f}**, "
        f"**master / CasADi = {master.wall / casadi.wall:.2f}** "
        f"(plain FMPy / CasADi = {plain.wall / casadi.wall:.2f}). "
        f"(1) and (2) agree to max |tip(1) − tip(2)| = {max_tip_diff(master, plain) * 1e3:.1e} mm "
        f"and {_ms(master.contact_time - plain.contact_time, signed=True)} in contact_time."
    )
    all_walls = "; ".join(f"{n} {', '.join(f'{r.wall:.3f}' for r in rs)}" for n, rs in runs.items())
    notes = [
        f"All timed runs [s]: {all_walls}.",
        "",
        "rhs evaluations: right-hand sides evaluated by the integrators, summed over the macro steps and the "
        "FMUs, Jacobians not included. Jacobians: (1) and (2) CVODE's dense difference quotients "
        f"({plain.jacobians} in (2), not counted by the master); (3) {casadi.jacobians}. "
        f"The master's own `rhs_evaluations` statistic is {master.extra.get('master stat rhs_evaluations', '?')}: "
        "it adds the magnetic unit's evaluations to the FMUs', and those accumulate over the runs of one "
        "assembly (warm-up and repeats) because `CasadiUnit.initialize` does not reset its counters.",
        "",
        "contact_time: first time the coil–target gap reaches 0 on the macro-step grid "
        "(`cosim.assembly.results.contact_time`, linear interpolation), the same for all three runs. "
        "Tip: the coil's position at node 8 (`finger.tip_position`), |·| the Euclidean norm.",
    ]
    if check:
        notes += ["", check]
    if args.convergence:
        log("convergence: master at h, h/2, h/4 against CasADi at rtol 1e-10 ...")
        notes += [
            "",
            "Coupling error of the master (single untimed runs; reference: CasADi at rtol 1e-10 on each grid):",
            "",
            convergence(s),
        ]

    print()
    print(tab)
    print()
    print(summary)
    print()
    print("\n".join(notes))

    header = [
        "# Benchmark: guidance scene",
        "",
        f"Written by `benchmarks/bench_guidance.py` on {datetime.datetime.now().isoformat(timespec='seconds')} "
        f"({platform.machine()}, Python {platform.python_version()}, cosim {cosim.__version__}, "
        f"CasADi {ca.__version__}, FMPy {fmpy.__version__}).",
        "",
        f"Scene `{SCENE}`: Gauss-Seidel {' → '.join(s.settings.order)}, macro step {h * 1e3:g} ms, "
        f"stop time {s.settings.stop_time:g} s ({s.n_steps} macro steps), rtol {rtol:g}, abstol {abstol:g} "
        f"(FMPy: rtol × nominal; the same scalar for CasADi). FMU integrator of the master: {s.integrator}. "
        f"FMUs: {', '.join(f'`{p.name}`' for p in s.fmu_paths.values())}. "
        f"Wall time of the simulation only, best of {args.repeat}.",
        "",
    ]
    args.output.write_text(
        "\n".join(header) + "\n" + tab + "\n\n" + summary + "\n\n" + "\n".join(notes) + "\n"
    )
    log(f"\nwritten {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
