"""Which integrator wraps a model-exchange FMU?  Measured, not assumed.

Integrates the guidance scene's finger FMU alone (10 kPa, from its straight
pose, so it swings into its bent equilibrium: stiff joint modes and the slow
first mode together) for ``--stop-time`` seconds with inputs held, the same
way the master does (restart at each macro step of ``--step``), with:

* CVODE BDF (SUNDIALS in FMPy; what the master uses),
* scipy Radau (implicit, finite-difference Jacobian),
* scipy RK45 (explicit, not stiff-capable),

all at the same relative tolerance, and reports wall time, right-hand-side
evaluations and the end-state difference from a tight CVODE reference.
Run: ``python benchmarks/bench_integrators.py``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from cosim.assembly import build
from cosim.config import params
from cosim.parts import finger as finger_part
from cosim.units import FmuModelExchangeUnit


def _unit(rtol: float) -> FmuModelExchangeUnit:
    pset = params.load("pneuflex", "finger")
    block = finger_part.fmu_block(pset)
    fmu = build.build(block)
    p = dict(zip(block.names("params"), block.p0, strict=True))
    p["tip_mass"] = 0.052
    unit = FmuModelExchangeUnit("finger", fmu.path, parameters=p, rtol=rtol)
    unit.initialize(0.0)
    return unit


def run_cvode(stop: float, h: float, rtol: float) -> tuple[np.ndarray, float, int]:
    unit = _unit(rtol)
    u = np.zeros(7)
    u[0] = 1e4
    unit.set_inputs(u)
    n = int(round(stop / h))
    t0 = time.perf_counter()
    for k in range(n):
        unit.step(k * h, h)
    wall = time.perf_counter() - t0
    x = unit.states
    nfev = unit.stats.rhs_evaluations
    unit.close()
    return x, wall, nfev


def run_scipy(method: str, stop: float, h: float, rtol: float) -> tuple[np.ndarray, float, int]:
    unit = _unit(rtol)
    u = np.zeros(7)
    u[0] = 1e4
    unit.set_inputs(u)
    nfev = 0

    def f(t: float, x: np.ndarray) -> np.ndarray:
        unit.set_states(x)
        return unit.derivatives()

    x = unit.states
    n = int(round(stop / h))
    t0 = time.perf_counter()
    for k in range(n):
        sol = solve_ivp(f, (k * h, (k + 1) * h), x, method=method, rtol=rtol, atol=rtol)
        x = sol.y[:, -1]
        nfev += sol.nfev
    wall = time.perf_counter() - t0
    unit.close()
    return x, wall, nfev


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop-time", type=float, default=0.1)
    ap.add_argument("--step", type=float, default=5e-4)
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-4, 1e-6, 1e-8])
    a = ap.parse_args()
    ref, _, _ = run_scipy("Radau", a.stop_time, a.step, 1e-11)
    rows = []
    for rtol in a.rtol:
        for name, fn in [
            ("CVODE BDF (FMPy)", lambda r=rtol: run_cvode(a.stop_time, a.step, r)),
            ("scipy Radau", lambda r=rtol: run_scipy("Radau", a.stop_time, a.step, r)),
            ("scipy RK45", lambda r=rtol: run_scipy("RK45", a.stop_time, a.step, r)),
        ]:
            x, wall, nfev = fn()
            rows.append((name, rtol, wall, nfev, float(np.max(np.abs(x - ref)))))
    print(f"finger FMU alone, {a.stop_time} s, macro step {a.step * 1e3:g} ms\n")
    print("| integrator | rtol | wall time [s] | rhs evaluations | max state error vs Radau rtol 1e-11 |")
    print("|---|---:|---:|---:|---:|")
    for name, rtol, wall, nfev, err in rows:
        print(f"| {name} | {rtol:g} | {wall:.3f} | {nfev} | {err:.2e} |")


if __name__ == "__main__":
    main()
