"""Benchmark: the guidance scene through its exported SSP, in our master and in other engines.

One process, side by side, best of ``--repeat`` (the repeats are interleaved so that a load
change on the machine hits every engine):

1. **cosim, scene**: ``cosim.run("guidance", algorithm="gauss-seidel", extrapolation=0)``, the
   scene itself (FMI 3.0 ME FMUs, CVODE in the master, the magnetic block algebraic).  The
   reference for the contact time.
2. **cosim, SSP**: ``cosim.run("guidance.ssp")``: the archive's FMI 2.0 CS FMUs with the
   scene's Gauss-Seidel algorithm.
3. **cosim, SSP, Jacobi**: our master on the archive with the engines' algorithm
   (:func:`cosim.export.engines.run_cosim`): fixed-step Jacobi, outputs sampled after ``doStep``.
4. **libcosim** (``libcosimpy``), 5. **FMPy** ``simulate_ssp``, 6. **ecos** (``ecospy``):
   the same archive, their fixed-step algorithm at the scene's 0.5 ms.
7. **FMPy** and 8. **libcosim** on the ``cosim export --target fmpy`` archive (connections
   carry deviations from the consistent initial values: FMPy starts every connection at 0).

Every run holds the inputs over the macro step (extrapolation 0, the archive exported with
``master.extrapolation = 0``): the engines' zero-order hold, so that (1) and (2) are one algorithm.

Timed: the simulation call of each engine (loading the archive included where the engine does
it inside that call: libcosim, FMPy and ecos unpack the archive and load the FMUs; our master
does too in (2) and (3)); not timed: the export.  An engine that is not installed or fails gets
a row saying so.  The table goes to stdout and ``benchmarks/results_ssp.md``.

Usage::

    .venv/bin/python benchmarks/bench_ssp.py [--repeat N] [--stop-time T] [--output FILE]
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import cosim
from cosim.core.events import contact_time
from cosim.export import engines, ssp

HERE = Path(__file__).resolve().parent
STEP = 5e-4
TIP = [f"finger.tip_position_{c}" for c in "xyz"]
TARGET = [f"target.position_{c}" for c in "xyz"]


def _contact_distance() -> float:
    """[m] centre distance at contact: the coil's and the magnet's contact radii."""
    from cosim.assembly import builder
    from cosim.config import scene

    psets = builder.Builder(scene.load("guidance"), None).psets
    return float(psets["coil"].values["contact_radius"] + psets["target"].values["contact_radius"])


DC = _contact_distance()


def _from_dataset(ds: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time, tip and gap (from the positions, as for the engines) after each step."""
    tip = ds["finger__tip_position"].values[1:]
    gap = np.linalg.norm(tip - ds["target__position"].values[1:], axis=1) - DC
    return ds["time"].values[1:], tip, gap


def runners(
    archive: Path, fmpy_archive: Path, stop: float
) -> dict[str, Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    def scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _from_dataset(cosim.run("guidance", stop_time=stop, algorithm="gauss-seidel", extrapolation=0))

    def ssp_gs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _from_dataset(cosim.run(archive, stop_time=stop))

    def engine(name: str, path: Path = archive) -> Callable[[], tuple[np.ndarray, np.ndarray, np.ndarray]]:
        def go() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            r = engines.run(name, path, [*TIP, *TARGET], stop, STEP, isolated=name != "cosim")
            tip = np.stack([r.values[v] for v in TIP], axis=1)
            gap = engines.distance(r, "finger.tip_position", "target.position") - DC
            return r.time, tip, gap

        return go

    return {
        "(1) cosim, scene (FMI 3.0 ME, Gauss-Seidel)": scene,  # the scene's "auto" is monolithic
        "(2) cosim, SSP (FMI 2.0 CS, Gauss-Seidel)": ssp_gs,
        "(3) cosim, SSP, Jacobi (engines' algorithm)": engine("cosim"),
        "(4) libcosim": engine("libcosim"),
        "(5) FMPy simulate_ssp": engine("fmpy-ssp"),
        "(6) ecos": engine("ecos"),
        "(7) FMPy simulate_ssp, --target fmpy": engine("fmpy-ssp", fmpy_archive),
        "(8) libcosim, --target fmpy": engine("libcosim", fmpy_archive),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--stop-time", type=float, default=0.6)
    p.add_argument("--output", type=Path, default=HERE / "results_ssp.md")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-ssp-") as tmp:
        hold = {"master.extrapolation": 0}
        archive = ssp.export_ssp("guidance", Path(tmp) / "guidance.ssp", overrides=hold)
        fmpy_archive = ssp.export_ssp("guidance", Path(tmp) / "fmpy.ssp", overrides=hold, target="fmpy")
        runs = runners(archive, fmpy_archive, args.stop_time)
        times: dict[str, list[float]] = {k: [] for k in runs}
        results: dict[str, Any] = {}
        for rep in range(args.repeat):
            for name, go in runs.items():
                if isinstance(results.get(name), str):
                    continue  # failed before: no retry
                t0 = time.perf_counter()
                try:
                    out = go()
                except Exception as exc:  # an engine's failure is a row of the table
                    results[name] = " ".join(str(exc).split())[:160]
                    print(f"{name}: {results[name]}", file=sys.stderr)
                    continue
                times[name].append(time.perf_counter() - t0)
                results[name] = out
                print(f"{name}: run {rep + 1} {times[name][-1]:.3f} s", file=sys.stderr)
    text = report(results, times, args)
    print(text)
    args.output.write_text(text)
    return 0


def report(results: dict[str, Any], times: dict[str, list[float]], args: argparse.Namespace) -> str:
    ref_name = next(iter(results))
    ref = results[ref_name]
    ref_ct = contact_time(ref[0], ref[2]) if not isinstance(ref, str) else math.nan
    jac = results.get("(3) cosim, SSP, Jacobi (engines' algorithm)")
    rows = [
        "| run | wall time [s], best of "
        f"{args.repeat} | contact_time | − (1) | max \\|tip − tip(1)\\| [mm] | max \\|tip − tip(3)\\| [mm] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, res in results.items():
        if isinstance(res, str):
            rows.append(f"| {name} | failed: {res} | | | | |")
            continue
        t, tip, gap = res
        ct = contact_time(t, gap)
        d1 = (
            np.linalg.norm(tip - ref[1], axis=1).max() * 1e3
            if not isinstance(ref, str) and tip.shape == ref[1].shape
            else math.nan
        )
        d3 = (
            np.linalg.norm(tip - jac[1], axis=1).max() * 1e3
            if not isinstance(jac, str) and jac is not None and tip.shape == jac[1].shape
            else math.nan
        )
        rows.append(
            f"| {name} | {min(times[name]):.3f} | {ct * 1e3:.3f} ms | {(ct - ref_ct) * 1e3:+.4f} ms "
            f"| {d1:.3g} | {d3:.3g} |"
        )
    stamp = datetime.datetime.now().isoformat(timespec="seconds")
    import fmpy

    head = (
        f"# Benchmark: guidance through its exported SSP\n\nWritten by `benchmarks/bench_ssp.py` on {stamp} "
        f"({platform.machine()}, Python {platform.python_version()}, FMPy {fmpy.__version__}, "
        f"{_versions()}). Scene `guidance`, stop time {args.stop_time:g} s, macro step 0.5 ms; "
        "`cosim export guidance --set master.extrapolation=0` (FMI 2.0 CS FMUs; (7), (8): `--target fmpy`), "
        "inputs held over the step everywhere. Wall time of the simulation call, best of "
        f"{args.repeat}; all timed runs: "
        + "; ".join(f"{k.split(')')[0]}) {', '.join(f'{x:.3f}' for x in v)}" for k, v in times.items() if v)
        + ".\n\n"
    )
    return head + "\n".join(rows) + "\n"


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    out = []
    for pkg in ("libcosimpy", "ecospy"):
        try:
            out.append(f"{pkg} {version(pkg)}")
        except PackageNotFoundError:
            out.append(f"{pkg} not installed")
    return ", ".join(out)


if __name__ == "__main__":
    raise SystemExit(main())
