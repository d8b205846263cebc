"""Benchmark of the co-simulation numerics (docs/numerics.md), side by side in one run:

1. **per-macro-step overhead** of our master against a plain hand-written FMPy loop over the
   same FMUs: (a) the guidance scene (Gauss-Seidel, 0.5 ms; the loop of
   ``bench_guidance.py``), (b) the split oscillator (two one-state FMUs, Jacobi, 1 ms), where
   the integration is cheap and the overhead shows;
2. **the monolithic reference**: the FMUs as one CVODE system (``cosim.verification.reference.monolithic_fmu``)
   against CasADi's ``cvodes`` on the same equations (``monolithic_casadi``), guidance scene;
3. **the work-precision table** of the guidance scene (``cosim accuracy guidance``, its defaults).

Wall times are of the simulations only (best of ``--repeat``, the repeats interleaved); FMU
builds, extraction and setup are not timed.  Writes ``results_numerics.md`` next to this file.

Usage::

    .venv/bin/python benchmarks/bench_numerics.py [--repeat N] [--skip-accuracy]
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
from pathlib import Path

import bench_guidance as bg  # benchmarks/ is the script's directory
import casadi as ca
import fmpy
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver

import cosim
from cosim.assembly import builder
from cosim.master import Master, MasterSettings
from cosim.verification import accuracy, linear, reference

RESULTS = Path(__file__).resolve().parent / "results_numerics.md"


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------- 1b. split oscillator


OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi)


def master_oscillator(h: float, stop: float, rtol: float) -> tuple[float, int]:
    units = linear.units(OSC, rtol)
    m = Master(units, linear.CONNECTIONS, MasterSettings(algorithm="jacobi", step=h, stop_time=stop))
    wall0 = time.perf_counter()
    r = m.run()
    wall = time.perf_counter() - wall0
    m.close()
    return wall, int(r.stats["macro_steps"])


def plain_oscillator(h: float, stop: float, rtol: float, tmp: str) -> tuple[float, np.ndarray]:
    """Jacobi over two FMPy FMU3Model + CVodeSolver, written out by hand (as in bench_guidance)."""
    path = linear.fmu_path()
    md = read_model_description(str(path))
    unz = extract(str(path), unzipdir=str(Path(tmp) / "osc"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    pa, pb = linear.testsystems.oscillator_parameters(OSC.lam, OSC.omega)
    fmus, solvers = [], []
    n = int(round(stop / h))
    wall0 = time.perf_counter()
    for name, p, x0 in (("a", pa, OSC.x10), ("b", pb, OSC.x20)):
        f = FMU3Model(
            guid=md.guid,
            unzipDirectory=unz,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName=name,
        )
        f.instantiate()
        f.setFloat64([vr[k] for k in p], list(p.values()))
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        f.enterContinuousTimeMode()
        f.setTime(0.0)
        f.setContinuousStates((ctypes.c_double * 1)(x0), 1)
        solvers.append(
            CVodeSolver(
                nx=1,
                nz=0,
                get_x=f.getContinuousStates,
                set_x=f.setContinuousStates,
                get_dx=f.getContinuousStateDerivatives,
                get_z=lambda z, nz: None,
                get_nominals=f.getNominalsOfContinuousStates,
                set_time=f.setTime,
                input=bg._NoInput(),
                startTime=0.0,
                relativeTolerance=rtol,
                maxNumSteps=20000,
            )
        )
        fmus.append(f)
    y = [f.getFloat64([vr["y"]])[0] for f in fmus]
    out = np.empty((n + 1, 2))
    out[0] = y
    for k in range(n):
        t, t1 = k * h, (k + 1) * h
        fmus[0].setFloat64([vr["u"]], [y[1]])
        fmus[1].setFloat64([vr["u"]], [y[0]])
        for f, s in zip(fmus, solvers, strict=True):
            s.reset(t)
            s.step(t, t1)
            f.setTime(t1)
        y = [f.getFloat64([vr["y"]])[0] for f in fmus]
        out[k + 1] = y
    wall = time.perf_counter() - wall0
    for f in fmus:
        f.terminate()
        f.freeInstance()
    return wall, out


def overhead_oscillator(repeat: int) -> str:
    h, stop, rtol = 1e-3, 1.0, 1e-6
    with tempfile.TemporaryDirectory() as tmp:
        plain_oscillator(h, 0.02, rtol, tmp)  # warm-up
        master_oscillator(h, 0.02, rtol)
        m, p = [], []
        for _ in range(repeat):
            m.append(master_oscillator(h, stop, rtol)[0])
            p.append(plain_oscillator(h, stop, rtol, tmp)[0])
    n = int(round(stop / h))
    bm, bp = min(m), min(p)
    return (
        f"| split oscillator, 2 one-state FMUs, Jacobi {h * 1e3:g} ms, {n} steps, rtol {rtol:g} "
        f"| {bm / n * 1e6:.1f} | {bp / n * 1e6:.1f} | {(bm - bp) / n * 1e6:+.1f} | {bm / bp:.2f} |"
    )


def overhead_guidance(repeat: int) -> str:
    s = bg.make_setup(None)
    with tempfile.TemporaryDirectory(prefix="bench-numerics-") as tmp:
        fmus = bg.plain_fmus(s, tmp)
        bg.run_master(s, dataclasses.replace(s.settings, stop_time=bg.WARMUP_STEPS * s.settings.step))
        bg.run_plain(s, fmus, bg.WARMUP_STEPS)
        m, p = [], []
        for _ in range(repeat):
            m.append(bg.run_master(s).wall)
            p.append(bg.run_plain(s, fmus).wall)
    n = s.n_steps
    bm, bp = min(m), min(p)
    return (
        f"| guidance, coil + finger FMUs, Gauss-Seidel {s.settings.step * 1e3:g} ms, {n} steps, rtol {s.rtol:g} "
        f"| {bm / n * 1e6:.1f} | {bp / n * 1e6:.1f} | {(bm - bp) / n * 1e6:+.1f} | {bm / bp:.2f} |"
    )


# --------------------------------------------------------------------------- 2. monolithic reference


def monolithic(repeat: int, stop: float) -> str:
    a = builder.assemble(cosim.config.scene.load("guidance"))
    grid = 5e-4 * np.arange(int(round(stop / 5e-4)) + 1)
    rows = []
    try:
        for rtol in (1e-8, 1e-10):
            f, c = [], []
            for _ in range(repeat):
                f.append(reference.from_assembly(a, grid, rtol, "fmu"))
                c.append(reference.from_assembly(a, grid, rtol, "casadi"))
            bf, bc = min(f, key=lambda r: r.wall_time), min(c, key=lambda r: r.wall_time)
            err, _ = accuracy.error(bf.outputs, bf.time, bc, accuracy.compared_keys(a))
            rows.append(
                f"| {rtol:g} | {bf.wall_time:.3f} | {bf.stats['rhs_evaluations']} "
                f"({bf.stats['jacobian_rhs_evaluations']} for Jacobians) | {bc.wall_time:.3f} "
                f"| {bc.stats['rhs_evaluations']} | {bf.wall_time / bc.wall_time:.2f} | {err:.1e} |"
            )
    finally:
        for u in a.units:
            u.close()
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument(
        "--skip-accuracy", action="store_true", help="skip the work-precision table (about 1 min)"
    )
    ap.add_argument("--output", type=Path, default=RESULTS)
    args = ap.parse_args(argv)

    log("1. per-macro-step overhead ...")
    over = [overhead_guidance(args.repeat), overhead_oscillator(args.repeat)]
    log("2. monolithic reference, FMUs vs CasADi ...")
    mono = monolithic(args.repeat, 0.6)
    acc_md = ""
    if not args.skip_accuracy:
        log("3. work-precision table of the guidance scene ...")
        ds = accuracy.run_accuracy("guidance", log=log)
        acc_md = accuracy.markdown(ds)
    lines = [
        "# Benchmark: co-simulation numerics",
        "",
        f"Written by `benchmarks/bench_numerics.py` on {datetime.datetime.now().isoformat(timespec='seconds')} "
        f"({platform.machine()}, Python {platform.python_version()}, cosim {cosim.__version__}, "
        f"CasADi {ca.__version__}, FMPy {fmpy.__version__}); best of {args.repeat}, simulation only.",
        "",
        "## 1. Per-macro-step cost: our master vs a plain FMPy loop over the same FMUs",
        "",
        "| workload | master [µs/step] | plain FMPy loop [µs/step] | overhead [µs/step] | master / plain |",
        "|---|---:|---:|---:|---:|",
        *over,
        "",
        "## 2. Monolithic reference, guidance scene 0.6 s (1201 output points): FMUs as one CVODE system vs CasADi `cvodes`",
        "",
        "| rtol | FMUs + CVODE [s] | rhs evaluations | CasADi cvodes [s] | rhs evaluations | FMU / CasADi | difference (error measure) |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        mono,
    ]
    if acc_md:
        lines += ["", "## 3. Work-precision, guidance scene (`cosim accuracy guidance`)", "", acc_md]
    text = "\n".join(lines) + "\n"
    print(text)
    args.output.write_text(text)
    log(f"written {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
