"""Per-macro-step cost of the master on a cheap unit: the Reference VanDerPol FMU (FMI 2.0 CS).

    .venv/bin/python benchmarks/bench_cheap_units.py [--steps N] [--repeat R]

Side by side in one run, on the same FMU, N macro steps of 1 ms each (outputs read at every
step, as a co-simulation must):

* ``fmpy loop``: FMPy's ``FMU2Slave`` in a plain Python loop, ``doStep`` then ``getReal``;
* ``cosim master``: :class:`cosim.master.Master` (Jacobi, zero-order hold) on the unit that a
  ``type = "fmu"`` part builds (:class:`cosim.units.fmu_cs.FmuCoSimulationUnit`), every step
  recorded;
* ``libcosimpy``: the Open Simulation Platform's libcosim (C++) through its Python binding,
  when ``import libcosimpy`` works (``pip install libcosimpy``; not a project dependency).

The best of R repetitions of each is reported in µs per macro step, with the ratio to the FMPy
loop.  Wall-clock costs on a shared machine vary; the ratio of the side-by-side runs is the
figure to compare.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.master import Master, MasterSettings
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.units.unpack import unpacked

FMU = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference-fmus" / "fmi2" / "VanDerPol.fmu"
H = 1e-3


def fmpy_loop(n: int) -> float:
    md = read_model_description(str(FMU))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(unpacked(FMU)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="plain",
    )
    vrs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    rows = []
    t0 = time.perf_counter()
    for k in range(n):
        fmu.doStep(k * H, H)
        rows.append(fmu.getReal(vrs))
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return wall


def cosim_master(n: int) -> float:
    unit = FmuCoSimulationUnit("vdp", FMU)
    result = Master([unit], [], MasterSettings(algorithm="jacobi", step=H, stop_time=n * H)).run()
    unit.close()
    assert result.status == "ok" and result.stats["macro_steps"] == n, result.message
    return float(result.wall_time)


def libcosimpy_run(n: int) -> float | None:
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        return None
    ex = CosimExecution.from_step_size(step_size=int(H * 1e9))
    ex.add_local_slave(CosimLocalSlave(fmu_path=str(FMU), instance_name="vdp"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    t0 = time.perf_counter()
    ex.simulate_until(int(n * H * 1e9))
    return time.perf_counter() - t0


def best(fn: Callable[[int], float | None], n: int, repeat: int) -> float | None:
    walls = [fn(n) for _ in range(repeat)]
    return None if walls[0] is None else min(w for w in walls if w is not None)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args(argv)
    rows = [
        (name, best(fn, a.steps, a.repeat))
        for name, fn in (
            ("fmpy loop", fmpy_loop),
            ("cosim master", cosim_master),
            ("libcosimpy", libcosimpy_run),
        )
    ]
    base = rows[0][1]
    assert base is not None
    print(f"VanDerPol FMI 2.0 CS, {a.steps} macro steps of {H * 1e3:g} ms, best of {a.repeat}")
    print(f"{'':14s} {'us/step':>9s} {'vs fmpy':>8s}")
    for name, wall in rows:
        if wall is None:
            print(f"{name:14s} {'n/a':>9s}   (not installed: pip install libcosimpy)")
            continue
        print(f"{name:14s} {wall / a.steps * 1e6:9.2f} {wall / base:8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
