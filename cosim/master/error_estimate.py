"""The coupling error estimate of a fixed-step run: step doubling on a sample (docs/reliability.md).

A fixed-step co-simulation has no error control, so every such run carries an
estimate of the error its macro step makes.  At about ``samples`` evenly spread
communication points ``t`` the master saves every unit's state, takes one step
of ``2h``, rolls every unit back and then takes its two ordinary steps of ``h``;
the normalised difference of the outputs at ``t + 2h``, ``D = |Y_2h - Y_h,h|``
(per port group, relative to the group's peak so far:
:class:`~cosim.core.algorithms.PortScale`), is a sample of the local error.
With a coupling of global order ``p`` (``p = extrapolation + 1``) the local
error of one step is ``C h^(p+1)`` and ``D = C h^(p+1) (2^(p+1) - 2)``, so the
estimate of the error one macro step makes is

    E = mean(D) / (2^(p+1) - 2)

in the normalisation of the adaptive master's ``tolerance`` (a per-step error,
not a bound on the global one).  The step that would meet a tolerance ``tol``
is ``h (tol / E)^(1/(p+1))``.  A sample whose step of ``2h`` fails (diverges)
counts as infinite: the run is then too close to its stability limit to be
vouched for.

The ordinary steps are untouched (every unit is rolled back exactly), so a run
with the estimate gives the same results as one without; the cost is one extra
step of ``2h`` per sample (10 % of the CPU time of a 600-step guidance run:
``benchmarks/bench_error_estimate.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from cosim.errors import SimulationError

if TYPE_CHECKING:
    from cosim.master.master import Master, Result

DEFAULT_SAMPLES = 32
"""Sampled step pairs per run."""


@dataclass
class SampledDoubling:
    """Step doubling at ``samples`` evenly spread pairs of the ``n_steps`` fixed steps of order ``order``."""

    n_steps: int
    order: int
    samples: int = DEFAULT_SAMPLES
    deltas: list[np.ndarray] = field(default_factory=list)
    """``|Y_h,h - Y_2h|`` of every sample (inf where the step of 2h failed)."""
    unit_steps: int = 0
    """Unit steps the sampled steps of 2h took (kept out of the run's ``unit_steps``)."""

    @property
    def every(self) -> int:
        """Steps between the starts of two sampled pairs (even, at least 2)."""
        n_pairs = self.n_steps // 2
        if n_pairs < 1 or self.samples < 1:
            return 0
        return 2 * max(1, math.ceil(n_pairs / self.samples))

    def due(self, k: int) -> bool:
        """Whether step ``k`` (0-based) starts a sampled pair."""
        every = self.every
        return every > 0 and k % every == 0 and k + 2 <= self.n_steps

    def add(self, delta: np.ndarray) -> None:
        """One sample: ``|Y_h,h - Y_2h|`` (inf where the step of 2h failed)."""
        self.deltas.append(np.asarray(delta, dtype=float))

    def estimate(self, norm: Callable[[np.ndarray], float]) -> float:
        """The estimated coupling error of one macro step, the mean over the samples measured by ``norm``
        (NaN: no samples)."""
        if not self.deltas:
            return math.nan
        values = [norm(d) if np.all(np.isfinite(d)) else math.inf for d in self.deltas]
        return sum(values) / len(values) / (2.0 ** (self.order + 1) - 2.0)

    def stats(
        self, step: float, tolerance: float, norm: Callable[[np.ndarray], float]
    ) -> dict[str, float | int]:
        """The estimate as dataset attributes (``coupling_error_*``), with the step that would meet ``tolerance``."""
        e = self.estimate(norm)
        if not math.isfinite(e):
            meet = math.nan
        else:
            meet = step if e <= tolerance else step * (tolerance / e) ** (1.0 / (self.order + 1))
        return {
            "coupling_error_estimate": e,
            "coupling_error_samples": len(self.deltas),
            "coupling_error_tolerance": tolerance,
            "coupling_error_step": meet,
            "coupling_error_unit_steps": self.unit_steps,
        }


# The two hooks of Master._run_fixed: they use the master's own state (it is this package's master).


def double_step(m: Master, t: float, h: float) -> np.ndarray:
    """One step of ``2h`` from ``t``, then every unit and the master's arrays rolled back to ``t``:
    the outputs at ``t + 2h`` (inf if the step failed)."""
    saved = m._save()
    arrays = (m._Y.copy(), {n: v.copy() for n, v in m._y.items()}, m._S)
    steps = [u.stats.steps for u in m.stateful]
    try:
        m._advance(t, 2 * h)
        out = m._outputs_vector().copy()
    except SimulationError:
        out = np.full(len(m._outputs_vector()), np.inf)
    m._restore(saved)
    m._discard(saved)
    for unit, n in zip(m.stateful, steps, strict=True):
        if m.coupling_estimate is not None:
            m.coupling_estimate.unit_steps += unit.stats.steps - n
        unit.stats.steps = n
    m._Y[:] = arrays[0]
    for name, v in arrays[1].items():
        m._y[name][:] = v
    m._S = arrays[2]
    m.network()
    return out


def difference(m: Master, big: np.ndarray) -> np.ndarray:
    """``|Y_h,h - Y_2h|``: the master's current outputs against those of the sampled step of 2h."""
    if not np.all(np.isfinite(big)):
        return np.full(len(big), np.inf)
    out = m._outputs_vector()
    m._ascale.update(out[len(m._Y) :])  # the algebraic outputs' peaks (the states' are kept)
    return np.abs(out - big)


def run_stats(m: Master) -> dict[str, float | int]:
    """The estimate of the master's fixed-step run as statistics (empty for other runs)."""
    est = m.coupling_estimate
    if est is None:
        return {}
    ny = len(m._Y)
    return est.stats(
        m.settings.step, m.settings.accuracy, lambda d: max(m._yscale.norm(d[:ny]), m._ascale.norm(d[ny:]))
    )


def verdict(result: Result) -> Result:
    """Status ``inaccurate`` (with the estimate and the step that would meet the tolerance) for an ``ok``
    fixed-step run whose estimate exceeds its tolerance; ``result`` is changed in place and returned."""
    e = result.stats.get("coupling_error_estimate")
    if result.status != "ok" or e is None or not e > result.stats["coupling_error_tolerance"]:
        return result
    tol = result.stats["coupling_error_tolerance"]
    meet = result.stats["coupling_error_step"]
    advice = (
        f"a macro step of about {meet:.3g} s would meet it"
        if math.isfinite(meet)
        else ("a step of 2h diverged at some sample: the macro step is near the coupling's stability limit")
    )
    note = (
        f"coupling error estimate {e:.3g} per macro step exceeds the tolerance {tol:g} "
        f"(master.accuracy; step doubling at {result.stats['coupling_error_samples']} samples): {advice}"
    )
    result.status = "inaccurate"
    result.message = f"{result.message}; {note}" if result.message else note
    return result
