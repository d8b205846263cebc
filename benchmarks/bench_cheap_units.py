"""Per-macro-step cost of the master on a cheap unit: the Reference VanDerPol FMU (co-simulation).

    .venv/bin/python benchmarks/bench_cheap_units.py [--steps N] [--repeat R] [--output FILE]

Side by side in one run, on the same FMU (FMI 2.0 and FMI 3.0), N macro steps of 1 ms each
(outputs read at every step, as a co-simulation must):

* ``doStep floor``: the FMU's own ``doStep`` and ``getReal``/``getFloat64`` through ctypes with
  preallocated arguments in a bare Python loop, nothing recorded: the least a Python master can
  cost per step (the FMU's work plus two ctypes calls);
* ``fmpy loop``: FMPy's ``FMU2Slave``/``FMU3Slave`` in a plain Python loop, ``doStep`` then
  ``getReal``/``getFloat64``, the values kept;
* ``cosim master``: :class:`cosim.master.Master` (Jacobi; nothing is coupled, so the default
  extrapolation is 0) on the unit that a ``type = "fmu"`` part builds
  (:class:`cosim.units.fmu_cs.FmuCoSimulationUnit`), every step recorded and checked;
* ``libcosimpy``: the Open Simulation Platform's libcosim (C++) through its Python binding,
  with a last-value observer and its log at the error level, when ``import libcosimpy`` works
  (the ``test`` extra; FMI 2.0 only).

The best of R repetitions of each is reported in µs per macro step, with the ratio to the FMPy
loop, and written as markdown to ``--output`` (default ``benchmarks/results_cheap_units.md``).
Wall-clock costs on a shared machine vary; the ratio of the side-by-side runs is the figure to
compare.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.master import Master, MasterSettings
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.units.unpack import unpacked

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data" / "reference-fmus"
H = 1e-3


def _fmu(version: str) -> Path:
    return DATA / f"fmi{version}" / "VanDerPol.fmu"


def _slave(version: str) -> tuple[object, list[int]]:
    """An initialised FMPy slave of the VanDerPol FMU and its output value references."""
    path = _fmu(version)
    md = read_model_description(str(path))
    cls = FMU2Slave if version == "2" else FMU3Slave
    fmu = cls(
        guid=md.guid,
        unzipDirectory=str(unpacked(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="plain",
    )
    vrs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    fmu.instantiate()
    if version == "2":
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    return fmu, vrs


def fmpy_loop(version: str, n: int) -> float:
    fmu, vrs = _slave(version)
    get = fmu.getReal if version == "2" else fmu.getFloat64  # type: ignore[attr-defined]
    rows = []
    t0 = time.perf_counter()
    for k in range(n):
        fmu.doStep(k * H, H)  # type: ignore[attr-defined]
        rows.append(get(vrs))
    wall = time.perf_counter() - t0
    fmu.terminate()  # type: ignore[attr-defined]
    fmu.freeInstance()  # type: ignore[attr-defined]
    return wall


def floor_loop(version: str, n: int) -> float:
    import ctypes

    fmu, vrs = _slave(version)
    comp, dll = fmu.component, fmu.dll  # type: ignore[attr-defined]
    cvrs, buf, nv = (ctypes.c_uint32 * len(vrs))(*vrs), (ctypes.c_double * len(vrs))(), len(vrs)
    if version == "2":
        do_step, get = dll.fmi2DoStep, dll.fmi2GetReal
        t0 = time.perf_counter()
        for k in range(n):
            do_step(comp, k * H, H, 0)
            get(comp, cvrs, nv, buf)
    else:
        do_step, get = dll.fmi3DoStep, dll.fmi3GetFloat64
        flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
        refs = [ctypes.byref(f) for f in flags]
        t0 = time.perf_counter()
        for k in range(n):
            do_step(comp, k * H, H, 0, *refs)
            get(comp, cvrs, nv, buf, nv)
    wall = time.perf_counter() - t0
    fmu.terminate()  # type: ignore[attr-defined]
    fmu.freeInstance()  # type: ignore[attr-defined]
    return wall


def cosim_master(version: str, n: int) -> float:
    """The master's run without its start (instantiating and initialising the FMU, which the
    other loops do before their timer too): ``Result.wall_time`` less one :meth:`Master.start`."""
    unit = FmuCoSimulationUnit("vdp", _fmu(version))
    master = Master([unit], [], MasterSettings(algorithm="jacobi", step=H, stop_time=n * H))
    t0 = time.perf_counter()
    master.start()
    start = time.perf_counter() - t0
    result = master.run()
    unit.close()
    assert result.status == "ok" and result.stats["macro_steps"] == n, result.message
    return float(result.wall_time) - start


def libcosimpy_run(version: str, n: int) -> float | None:
    if version != "2":
        return None  # libcosim takes FMI 1.0/2.0 only
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        return None
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=int(H * 1e9))
    ex.add_local_slave(CosimLocalSlave(fmu_path=str(_fmu(version)), instance_name="vdp"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    t0 = time.perf_counter()
    ex.simulate_until(int(n * H * 1e9))
    return time.perf_counter() - t0


RUNS: tuple[tuple[str, Callable[[str, int], float | None]], ...] = (
    ("doStep floor", floor_loop),
    ("fmpy loop", fmpy_loop),
    ("cosim master", cosim_master),
    ("libcosimpy", libcosimpy_run),
)


def measure(versions: list[str], n: int, repeat: int) -> dict[tuple[str, str], float | None]:
    """Best wall time [s] of ``repeat`` rounds per (FMI version, run); the runs interleaved."""
    walls: dict[tuple[str, str], list[float]] = {}
    for _ in range(repeat):
        for version in versions:
            for name, fn in RUNS:
                wall = fn(version, n)
                if wall is not None:
                    walls.setdefault((version, name), []).append(wall)
    return {
        (v, name): min(walls[(v, name)]) if (v, name) in walls else None for v in versions for name, _ in RUNS
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--fmi", nargs="+", default=["2", "3"], choices=["2", "3"])
    p.add_argument("--output", default=str(ROOT / "benchmarks" / "results_cheap_units.md"))
    a = p.parse_args(argv)
    load0 = os.getloadavg()[0]
    best = measure(a.fmi, a.steps, a.repeat)
    load1 = os.getloadavg()[0]
    lines = [
        f"VanDerPol (Modelica Reference FMUs) co-simulation, {a.steps} macro steps of {H * 1e3:g} ms, "
        f"best of {a.repeat} interleaved rounds; 1-min load average {load0:.1f} before, {load1:.1f} after; "
        f"Python {platform.python_version()}.",
        "",
        "| FMI | run | µs per macro step | vs fmpy loop | master overhead over the floor [µs] |",
        "|---|---|---:|---:|---:|",
    ]
    for v in a.fmi:
        base, floor = best[(v, "fmpy loop")], best[(v, "doStep floor")]
        assert base is not None and floor is not None
        for name, _ in RUNS:
            wall = best[(v, name)]
            if wall is None:
                why = "FMI 2.0 only" if v != "2" else "not installed: pip install libcosimpy"
                lines.append(f"| {v}.0 | {name} | n/a ({why}) | | |")
                continue
            over = f"{(wall - floor) / a.steps * 1e6:.2f}" if name == "cosim master" else ""
            lines.append(f"| {v}.0 | {name} | {wall / a.steps * 1e6:.2f} | {wall / base:.2f} | {over} |")
    text = "\n".join(lines)
    print(text)
    Path(a.output).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
