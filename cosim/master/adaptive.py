"""The adaptive macro step of the master (docs/numerics.md, "Adaptive macro step").

Steps ``H = q · nq`` with the quantum ``q = step / 2^(J+1)``; step doubling (one
step of ``H`` against two of ``H/2``, every unit rolled back in between) or the
predictor estimate; a rejected step rolls every unit back and divides ``H`` by a
power of two; ``H`` doubles only where the time grid allows (and up to
``step_max``, rounded down to ``step / 2^c``), so the output grid
``t0 + k·step`` is hit exactly.

This module holds the step-size arithmetic (:func:`grid`, :func:`shrink`); the loop itself is
:meth:`cosim.master.master.Master._run_adaptive`, which owns the units' states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from cosim.errors import SimulationError

if TYPE_CHECKING:
    from cosim.master.master import _Step
    from cosim.master.settings import MasterSettings


@dataclass
class Attempt:
    """One tried step of ``H`` from ``t``: its error estimate and the sub-steps to accept."""

    err: float
    converged: bool
    failure: SimulationError | None
    steps: list[tuple[float, _Step]]


@dataclass
class Grid:
    """The quantised time grid of an adaptive run: ``t = t0 + m q``, steps of ``nq`` quanta."""

    q: float
    n_max: int
    """Quanta per output step."""
    n_min: int
    n_cap: int
    """Quanta of the largest step: ``step_max`` rounded down to ``step / 2^c``."""
    order: int
    """Local order of the error estimate (the step-size controller's exponent)."""


def grid(s: MasterSettings) -> Grid:
    """The quantised time grid of an adaptive run with settings ``s``."""
    J = max(0, math.ceil(math.log2(s.step / s.min_step()) - 1e-9))
    n_max = 2 ** (J + 1)
    n_cap = n_max
    if 0 < s.step_max < s.step:
        n_cap = max(2, n_max >> max(0, math.ceil(math.log2(s.step / s.step_max) - 1e-9)))
    order = s.extrapolation + (2 if s.error_estimate == "doubling" else 1)
    return Grid(s.step / n_max, n_max, 2, n_cap, order)


def grow(nq: int, m: int, err: float, tolerance: float, g: Grid) -> int:
    """Quanta of the next step after an accepted one: doubled where the estimate allows it and
    the grid does (the step starts on a multiple of its doubled length, within ``n_cap``)."""
    fac = 2.0 if err == 0 else 0.9 * (tolerance / err) ** (1.0 / g.order)
    if fac >= 2.0 and m % (2 * nq) == 0 and 2 * nq <= g.n_cap:
        return 2 * nq
    return nq


def shrink(nq: int, err: float, tolerance: float, g: Grid) -> int:
    """Quanta of the next try after a rejection: halved as often as the estimate asks."""
    fac = 0.9 * (tolerance / err) ** (1.0 / g.order) if math.isfinite(err) else 0.25
    halvings = max(1, math.ceil(-math.log2(max(fac, 1e-6))))
    while halvings and nq > g.n_min:
        nq //= 2
        halvings -= 1
    return nq
