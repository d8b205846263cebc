"""The split oscillator of :mod:`cosim_models.testsystems` as co-simulation units.

Two first-order model-exchange FMUs (the same CasADi-built FMU, two
parameter sets) or, for either unit, a co-simulation FMU, coupled
``a.y -> b.u`` and ``b.y -> a.u``.  The analytic solution is
:func:`cosim_models.testsystems.oscillator_solution`; the tests of the
master's convergence orders, the stress suite and ``bench_numerics.py`` use it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from cosim_models import testsystems

from cosim.assembly import build
from cosim.master import Connection, MasterSettings, Result, global_tolerance
from cosim.units import FmuModelExchangeUnit, Unit


@dataclass(frozen=True)
class Oscillator:
    """``x' = [[-λ, ω], [-ω, -λ]] x`` split into units ``a`` (x1) and ``b`` (x2)."""

    lam: float = 0.5  # decay rate λ [1/s]
    omega: float = 2.0 * np.pi  # angular frequency ω [rad/s]
    x10: float = 1.0
    x20: float = 0.0

    def solution(self, t: np.ndarray) -> np.ndarray:
        return testsystems.oscillator_solution(t, self.lam, self.omega, self.x10, self.x20)


def fmu_path() -> Path:
    """The first-order model-exchange FMU (built once, cached by content hash)."""
    return build.build(testsystems.first_order()).path


def units(osc: Oscillator, rtol: float = 1e-10, replace: dict[str, Unit] | None = None) -> list[Unit]:
    """Units ``a`` and ``b`` (model exchange, CVODE at ``rtol``), or the given replacements."""
    pa, pb = testsystems.oscillator_parameters(osc.lam, osc.omega)
    path = fmu_path()
    out: list[Unit] = []
    for name, params, x0 in (("a", pa, osc.x10), ("b", pb, osc.x20)):
        if replace and name in replace:
            out.append(replace[name])
        else:
            out.append(FmuModelExchangeUnit(name, path, params, np.array([x0]), rtol=rtol))
    return out


CONNECTIONS = [Connection("a", "y", "b", "u"), Connection("b", "y", "a", "u")]


def simulate(
    osc: Oscillator, settings: MasterSettings, replace: dict[str, Unit] | None = None, rtol: float = 1e-10
) -> Result:
    """Run the master on the split oscillator."""
    us = units(osc, rtol, replace)
    try:
        return global_tolerance.run(us, CONNECTIONS, settings)
    finally:
        for u in us:
            u.close()


def error(osc: Oscillator, result: Result) -> float:
    """``max_t max(|x1 - x1_exact|, |x2 - x2_exact|)`` over the recorded samples."""
    exact = osc.solution(result.time)
    got = np.column_stack([result.outputs["a.y"][:, 0], result.outputs["b.y"][:, 0]])
    return float(np.max(np.abs(got - exact)))


__all__ = ["CONNECTIONS", "Oscillator", "error", "fmu_path", "simulate", "units"]
