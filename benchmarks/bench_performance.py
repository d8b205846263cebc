"""Issue 16, "the right answer ten times sooner": every goal's figure beside its anchor, in one run.

1. **Guidance, 0.6 s** (the scene's rtol 1e-6, 0.5 ms grid): the default (``auto`` = monolithic)
   against the former default (Gauss-Seidel, hold), Gauss-Seidel with extrapolation 2 with and
   without CVODE's history across macro steps, the plain FMPy loop (``bench_guidance.run_plain``,
   the same FMUs without cosim) and CasADi ``cvodes`` on the same equations (``run_reference``).
   Errors against the monolithic reference at rtol 1e-10: the contact time and the tip error
   ``max |tip - tip_ref| / max |tip_ref|`` (the measure of ``cosim accuracy`` on the tip port).
2. **Scaling in fingers**: N = 1, 2, 4, 8 fingers, each with its coil, its target and its
   magnetic block, 0.05 s; Gauss-Seidel (hold) per macro step with the algebraic blocks a unit
   depends on refreshed before it, against the former refresh of every block before every unit,
   and the monolithic algorithm; the exponent ``p`` of ``cost ∝ N^p`` (least squares, N = 1..8).
3. **Finger right-hand side**: ``fmi3SetContinuousStates`` + ``fmi3GetContinuousStateDerivatives``
   of the 8-segment finger FMU built from the recursive formulation and from the former one (built
   once into the FMU cache), and the recursive one compiled as CasADi compiles it (no optimisation
   level: the FMUs before ``BUILD_FORMAT`` 4, built into a temporary directory), beside the cost of
   one ctypes call [µs], and their generated C; timed from Python (ctypes, as the master calls it)
   and from C (``fmu_rhs_harness.c``, compiled here with gcc: the FMU's own cost).  The default's
   row in table 1 has the same "before" beside it: the default run on FMUs compiled that way.

Wall times are best of ``--repeat``, the repeats of one table interleaved.  Writes
``results_performance.md`` and the README block between ``<!-- performance:begin -->`` and
``<!-- performance:end -->``.

Usage::

    .venv/bin/python benchmarks/bench_performance.py [--repeat N] [--no-readme]
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import ctypes
import dataclasses
import datetime
import os
import platform
import re
import shutil
import subprocess
import tempfile
import time
import tomllib
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import bench_guidance as bg
import fmpy
import numpy as np

from cosim.assembly import builder, fmu_fixes
from cosim.config import scene as scene_mod
from cosim.master import Master, MasterSettings
from cosim.verification import reference

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results_performance.md"
README = HERE.parent / "README.md"
BEGIN, END = "<!-- performance:begin -->", "<!-- performance:end -->"
REF_RTOL = 1e-10
# the sampled coupling-error estimate of fixed-step co-simulation (extra steps) is off: the algorithms alone
NO_SAMPLES = (
    {"error_samples": 0} if "error_samples" in {f.name for f in dataclasses.fields(MasterSettings)} else {}
)


UNOPTIMISED = "cosim default, FMUs compiled as CasADi does (`-O0`, before)"


@contextlib.contextmanager
def unoptimised_builds(directory: str) -> Iterator[None]:
    """FMU builds into ``directory`` as CasADi compiles them (no optimisation level, no pragma:
    ``fmu_fixes`` step 4 undone), for the side-by-side "before"."""
    saved = os.environ.get("COSIM_FMU_DIR"), fmu_fixes.COMPILER_FLAGS, fmu_fixes.patch_model_code
    os.environ["COSIM_FMU_DIR"] = directory
    fmu_fixes.COMPILER_FLAGS = ("-O0",)
    fmu_fixes.patch_model_code = lambda path, name: None  # type: ignore[assignment]
    try:
        yield
    finally:
        if saved[0] is None:
            os.environ.pop("COSIM_FMU_DIR", None)
        else:
            os.environ["COSIM_FMU_DIR"] = saved[0]
        fmu_fixes.COMPILER_FLAGS, fmu_fixes.patch_model_code = saved[1], saved[2]  # type: ignore[assignment]


def _tip_error(tip: np.ndarray, ref_tip: np.ndarray) -> float:
    return float(np.max(np.abs(tip - ref_tip)) / np.max(np.abs(ref_tip)))


def guidance(repeat: int) -> tuple[str, dict[str, float]]:
    """Goal 1: the table and the headline figures."""
    s = bg.make_setup(0.6)
    grid = s.grid
    asm = builder.assemble(s.scene, stop_time=0.6)
    ref = reference.from_assembly(asm, grid, rtol=REF_RTOL)
    ref_tip = ref.outputs["finger.tip_position"]
    ref_ct = bg.results.contact_time(grid, ref.outputs["magnetics.gap_coil_target"][:, 0])
    base = dataclasses.replace(s.settings)
    variants = {
        "cosim default: `auto` = monolithic": dict(algorithm="auto"),
        UNOPTIMISED: dict(algorithm="auto"),
        "Gauss-Seidel, hold (the former default)": dict(algorithm="gauss-seidel", extrapolation=0),
        "Gauss-Seidel, extrapolation 2, CVODE restarted every step": dict(
            algorithm="gauss-seidel", extrapolation=2, cvode_history=False
        ),
        "Gauss-Seidel, extrapolation 2, CVODE history kept": dict(algorithm="gauss-seidel", extrapolation=2),
    }
    tmp = tempfile.mkdtemp(prefix="bench-perf-")
    fmus = bg.plain_fmus(s, tmp)
    unoptimised = tempfile.mkdtemp(prefix="bench-perf-O0-")
    casadi = bg.make_reference(s, s.rtol, s.rtol)
    runs: dict[str, list[bg.RunResult]] = {
        k: [] for k in [*variants, "plain FMPy loop (Gauss-Seidel, hold)", "CasADi `cvodes`, monolithic"]
    }
    for _ in range(repeat):
        for label, kw in variants.items():
            with unoptimised_builds(unoptimised) if label == UNOPTIMISED else contextlib.nullcontext():
                s.assembly = builder.assemble(s.scene, stop_time=0.6)
            runs[label].append(bg.run_master(s, dataclasses.replace(base, **kw, **NO_SAMPLES)))
        runs["plain FMPy loop (Gauss-Seidel, hold)"].append(bg.run_plain(s, fmus))
        runs["CasADi `cvodes`, monolithic"].append(bg.run_reference(s, casadi))
    shutil.rmtree(unoptimised, ignore_errors=True)
    best = {k: min(v, key=lambda r: r.wall) for k, v in runs.items()}
    casadi_wall = best["CasADi `cvodes`, monolithic"].wall
    n = s.n_steps
    lines = [
        "| run | wall [s] | / CasADi | per output step [µs] | integrator steps per step | contact − reference | tip error |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for label, r in best.items():
        steps = r.extra.get("master stat integrator_steps", r.steps)
        lines.append(
            f"| {label} | {r.wall:.3f} | {r.wall / casadi_wall:.2f} | {r.wall / n * 1e6:.0f} | "
            f"{steps / n:.2f} | {(r.contact_time - ref_ct) * 1e3:+.4f} ms | {_tip_error(r.tip, ref_tip):.2e} |"
        )
    mono = best["cosim default: `auto` = monolithic"]
    gs = best["Gauss-Seidel, hold (the former default)"]
    figures = {
        "mono_wall": mono.wall,
        "mono_over_casadi": mono.wall / casadi_wall,
        "unoptimised_over_casadi": best[UNOPTIMISED].wall / casadi_wall,
        "gs_over_mono": gs.wall / mono.wall,
        "mono_tip_error": _tip_error(mono.tip, ref_tip),
        "ref_contact_ms": ref_ct * 1e3,
    }
    head = (
        f"Guidance, 0.6 s ({n} output steps of 0.5 ms), rtol {s.rtol:g}; reference: the monolithic FMU "
        f"system at rtol {REF_RTOL:g} (contact {ref_ct * 1e3:.4f} ms). Best of {repeat}, interleaved; "
        "the co-simulations without the sampled coupling-error estimate (`error_samples = 0`)."
    )
    return head + "\n\n" + "\n".join(lines), figures


# --------------------------------------------------------------------------- goal 2: N fingers


def _fingers_scene(n: int) -> scene_mod.Scene:
    """The guidance scene with ``n`` fingers 60 mm apart, each with its coil, target and magnetic block."""
    path = scene_mod.resolve("guidance")
    raw = tomllib.loads(path.read_text())
    parts, conns = raw["parts"], raw["connections"]
    new_parts: dict[str, Any] = {}
    new_conns: list[dict[str, str]] = []
    for i in range(n):
        ren = {name: f"{name}{i}" for name in parts}
        for name, part in parts.items():
            p = copy.deepcopy(part)
            for key in ("mount", "offset_from"):
                if key in p:
                    p[key] = ren[p[key]]
            if "elements" in p:
                p["elements"] = [ren[e] for e in p["elements"]]
            if name == "finger":
                p["base"] = {"value": [0.0, 60.0 * i, 0.0], "unit": "mm"}
            new_parts[ren[name]] = p
        for c in conns:
            (su, sp), (du, dp) = c["from"].split(".", 1), c["to"].split(".", 1)
            sp, dp = sp.replace("coil_", f"coil{i}_").replace("target_", f"target{i}_"), dp
            dp = dp.replace("coil_", f"coil{i}_").replace("target_", f"target{i}_")
            new_conns.append({"from": f"{ren[su]}.{sp}", "to": f"{ren[du]}.{dp}"})
    raw["parts"], raw["connections"] = new_parts, new_conns
    raw["master"]["order"] = [f"{u}{i}" for i in range(n) for u in ("coil", "finger")]
    raw["report"] = {"contact_pair": ["coil0", "target0"], "tip": "finger0.tip_position", "coil": "coil0"}
    return scene_mod.from_dict(raw, f"<{n} fingers>")


def _per_step(sc: scene_mod.Scene, algorithm: str, full_refresh: bool, stop: float) -> tuple[float, int]:
    asm = builder.assemble(sc, stop_time=stop)
    st = dataclasses.replace(asm.settings, algorithm=algorithm, extrapolation=0, **NO_SAMPLES)
    master = Master(asm.units, asm.connections, st, asm.fixed_inputs, asm.monitors)
    if full_refresh:
        master._upstream = {name: list(master.algebraic) for name in master._upstream}
    try:
        r = master.run()
    finally:
        master.close()
    if r.status != "ok":
        raise SystemExit(f"{algorithm} failed: {r.message}")
    steps = r.stats["macro_steps"]
    return r.wall_time / steps, int(r.stats["algebraic_evaluations"]) // steps


def scaling(repeat: int, stop: float = 0.05) -> tuple[str, dict[str, float]]:
    ns = (1, 2, 4, 8)
    cases = {
        "Gauss-Seidel, upstream refresh": ("gauss-seidel", False),
        "Gauss-Seidel, refresh of every block (before)": ("gauss-seidel", True),
        "monolithic": ("monolithic", False),
    }
    scenes = {n: _fingers_scene(n) for n in ns}
    cost: dict[str, dict[int, float]] = {k: {} for k in cases}
    evals: dict[str, dict[int, int]] = {k: {} for k in cases}
    for _ in range(repeat):
        for n in ns:
            for label, (alg, full) in cases.items():
                c, e = _per_step(scenes[n], alg, full, stop)
                cost[label][n] = min(cost[label].get(n, np.inf), c)
                evals[label][n] = e
    lines = [
        "| run | "
        + " | ".join(f"N = {n} [µs/step]" for n in ns)
        + " | exponent p | magnetic evaluations per step, N = 8 |",
        "|---|" + "---:|" * (len(ns) + 2),
    ]
    figures: dict[str, float] = {}
    for label in cases:
        p = float(np.polyfit(np.log(ns), np.log([cost[label][n] for n in ns]), 1)[0])
        figures[label] = p
        row = " | ".join(f"{cost[label][n] * 1e6:.0f}" for n in ns)
        ev = evals[label][8] if label != "monolithic" else "–"
        lines.append(f"| {label} | {row} | {p:.2f} | {ev} |")
    head = (
        f"N fingers 60 mm apart, each with its coil, target and magnetic block (the guidance scene "
        f"repeated), {stop:g} s at 0.5 ms, zero-order hold; best of {repeat}."
    )
    return head + "\n\n" + "\n".join(lines), figures


# --------------------------------------------------------------------------- goal 3: finger rhs


def _rhs_us(unit: Any, calls: int) -> tuple[float, float]:
    """µs per ``fmi3SetContinuousStates`` + ``fmi3GetContinuousStateDerivatives`` of a started unit,
    and per ``fmi3SetTime`` (the cost of one ctypes call: the floor under the first)."""
    fmu, nx = unit.fmu, unit.nx
    x = (ctypes.c_double * nx)(*(0.1 * np.sin(np.arange(nx))))
    dx = (ctypes.c_double * nx)()
    set_x, get_dx, set_t, comp = (
        fmu.dll.fmi3SetContinuousStates,
        fmu.dll.fmi3GetContinuousStateDerivatives,
        fmu.dll.fmi3SetTime,
        fmu.component,
    )
    t0 = time.perf_counter()
    for _ in range(calls):
        set_x(comp, x, nx)
        get_dx(comp, dx, nx)
    t1 = time.perf_counter()
    for _ in range(calls):
        set_t(comp, 0.0)
    t2 = time.perf_counter()
    return (t1 - t0) / calls * 1e6, (t2 - t1) / calls * 1e6


def _harness(directory: str) -> str:
    """``fmu_rhs_harness.c`` compiled into ``directory`` ("" without gcc or if it fails)."""
    gcc = shutil.which("gcc")
    exe = os.path.join(directory, "fmu_rhs_harness")
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [str(gcc), "-O2", f"-I{include}", str(HERE / "fmu_rhs_harness.c"), "-o", exe, "-ldl", "-lm"]
    if gcc is None or subprocess.run(cmd, capture_output=True).returncode != 0:
        return ""
    return exe


def _rhs_us_c(harness: str, unit: Any, calls: int, repeat: int) -> float:
    """µs per rhs of ``unit``'s binary timed by the C harness (best of ``repeat``; nan without it)."""
    lib = (
        Path(unit.unzipdir)
        / "binaries"
        / fmpy.platform_tuple
        / (unit.md.modelExchange.modelIdentifier + fmpy.sharedLibraryExtension)
    )
    if not harness or not lib.is_file():
        return float("nan")
    run = subprocess.run(
        [harness, str(lib), str(unit.nx), str(calls), str(repeat)], capture_output=True, text=True
    )
    return float(run.stdout.split()[0]) if run.returncode == 0 else float("nan")


def finger_rhs(repeat: int, calls: int = 5000) -> tuple[str, dict[str, float]]:
    """Goal 3: the finger FMU (8 segments) built from the recursive and from the former formulation,
    and the recursive one compiled as CasADi does (:func:`unoptimised_builds`)."""
    from cosim_models import finger as finger_model

    from cosim.assembly import build
    from cosim.units import FmuModelExchangeUnit

    sc = scene_mod.load("guidance")
    asm = builder.assemble(sc, stop_time=0.01)
    new = asm.blocks["finger"]
    n = int(new.options["segments"])
    old = dataclasses.replace(
        new, function=finger_model.reference_function(n), options={**new.options, "formulation": "reference"}
    )
    units, sizes = {}, {}
    unoptimised = tempfile.mkdtemp(prefix="bench-perf-O0-")
    for label, blk in (
        ("recursive (articulated body)", new),
        ("recursive, compiled as CasADi does (`-O0`, before)", new),
        ("former (M(q) expanded, LDL)", old),
    ):
        with unoptimised_builds(unoptimised) if "-O0" in label else contextlib.nullcontext():
            path = build.build(blk).path
        with zipfile.ZipFile(path) as z:
            sizes[label] = sum(i.file_size for i in z.infolist() if i.filename.endswith(".c")) / 1e6
        u = FmuModelExchangeUnit(
            label, path, dict(zip(blk.names("params"), blk.p0, strict=True)), np.zeros(4 * n)
        )
        u.initialize(0.0)
        units[label] = u
    best: dict[str, float] = {}
    in_c: dict[str, float] = {}
    floor = np.inf
    harness_dir = tempfile.mkdtemp(prefix="bench-perf-harness-")
    harness = _harness(harness_dir)
    for _ in range(repeat):
        for label, u in units.items():
            us, call = _rhs_us(u, calls)
            best[label] = min(best.get(label, np.inf), us)
            floor = min(floor, call)
            in_c[label] = min(in_c.get(label, np.inf), _rhs_us_c(harness, u, 4 * calls, 3))
    for u in units.values():
        u.close()
    for directory in (unoptimised, harness_dir):
        shutil.rmtree(directory, ignore_errors=True)
    lines = [
        "| finger FMU, 8 segments | rhs from Python (ctypes) [µs] | rhs from C [µs] | generated C [MB] |",
        "|---|---:|---:|---:|",
    ]
    lines += [f"| {k} | {best[k]:.1f} | {in_c[k]:.1f} | {sizes[k]:.2f} |" for k in units]
    lines.append(f"| one ctypes call (`fmi3SetTime`), the floor | {floor:.2f} | – | – |")
    keys = list(units)
    figures = {"new": best[keys[0]], "O0": best[keys[1]], "old": best[keys[2]], "floor": floor}
    figures.update({"new_c": in_c[keys[0]], "O0_c": in_c[keys[1]]})
    return "\n".join(lines), figures


def _write_readme(block: str) -> None:
    text = README.read_text()
    if BEGIN not in text or END not in text:
        print(f"README.md has no {BEGIN} ... {END} block; not written")
        return
    new = re.sub(
        re.escape(BEGIN) + ".*?" + re.escape(END), BEGIN + "\n" + block + "\n" + END, text, flags=re.S
    )
    README.write_text(new)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-readme", action="store_true")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    t1, f1 = guidance(args.repeat)
    print(t1, flush=True)
    t2, f2 = scaling(args.repeat)
    print(t2, flush=True)
    t3, f3 = finger_rhs(args.repeat)
    print(t3, flush=True)
    load1 = os.getloadavg()[0]
    stamp = datetime.datetime.now().isoformat(timespec="seconds")
    goals = "\n".join(
        [
            "| goal | target | measured |",
            "|---|---|---|",
            f"| 1. default guidance run, wall | ≤ 0.25 s | {f1['mono_wall']:.3f} s (load {load0:.1f}-{load1:.1f} on {os.cpu_count()} CPUs) |",
            f"| 1. default / CasADi native | ≤ 0.2 | {f1['mono_over_casadi']:.2f} (FMUs compiled as before: {f1['unoptimised_over_casadi']:.2f}) |",
            f"| 1. tip error of the default | ≤ 1e-3 | {f1['mono_tip_error']:.1e} |",
            f"| 1. former default / default | ≈ 10 | {f1['gs_over_mono']:.1f} |",
            f"| 2. exponent in fingers, Gauss-Seidel | ≤ 1.0 | {f2['Gauss-Seidel, upstream refresh']:.2f} (before: {f2['Gauss-Seidel, refresh of every block (before)']:.2f}) |",
            f"| 2. exponent in fingers, monolithic | ≤ 1.0 | {f2['monolithic']:.2f} |",
            f"| 3. finger (8 segments) rhs | ≤ 5 µs | {f3['new']:.1f} µs from Python, {f3['new_c']:.1f} µs from C (compiled as before: {f3['O0']:.1f} and {f3['O0_c']:.1f} µs; former formulation {f3['old']:.1f} µs; one ctypes call {f3['floor']:.2f} µs) |",
        ]
    )
    block = (
        f"Measured by `benchmarks/bench_performance.py` on {stamp} ({platform.machine()}, Python "
        f"{platform.python_version()}); full tables in `benchmarks/results_performance.md`.\n\n{goals}\n\n{t1}\n\n{t2}\n\n{t3}"
    )
    RESULTS.write_text(
        f"# Benchmark: performance (issue 16)\n\n{block}\n\n## Scaling in fingers\n\n{t2}\n\n"
        f"## Finger right-hand side\n\n{t3}\n"
    )
    print(goals)
    if not args.no_readme:
        _write_readme(block)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
