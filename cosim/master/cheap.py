"""The master's per-step fast path for cheap, unconnected units (benchmarks/bench_cheap_units.py).

When a fixed-step run has nothing to couple (no connections, no inputs, no algebraic units, no
limit monitors) and uses the explicit coupling with the zero-order hold, a macro step is: step
every unit and read its outputs.  :class:`FastSteps` does exactly that per step, in a loop of
its own over the steps between two that the general path takes (the sampled error estimate),
writing the outputs straight into a block of recorded rows (a co-simulation FMU's ``get``
writes into the row itself: ``fast_step``), and does the bookkeeping once per block of
:data:`BLOCK` steps: the divergence check (the first bad row
is reported at its time, the rows before it are recorded, as on the general path), the running
output peaks of the error scales, the records and the master's history.  The general path
(:meth:`Master._advance`) computes the same outputs here, a zero coupling estimate and the same
checks, so the results and counters are the same; only a failing run has stepped its units up
to the end of the block before it reports.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import SimulationError

if TYPE_CHECKING:
    from cosim.master.master import Master

BLOCK = 256
"""Macro steps between two bookkeeping passes of the fast path."""


def applies(m: Master) -> bool:
    """Does the fast path apply to the run of ``m`` (module docstring)?"""
    s = m.settings
    units = list(m.units.values())
    return not (
        m.connections
        or m.monitors
        or m.algebraic
        or s.adaptive
        or s.extrapolation
        or m._coupling != "explicit"
        or any(u.n_inputs for u in units)
        or [u.name for u in units] != [u.name for u in m.stateful]
    )


def _stepper(u: Any, rows: np.ndarray, sl: slice) -> Callable[[float, float, int], None]:
    """``step(t, h, i)``: one macro step of ``u`` from ``t``, its outputs into ``rows[i, sl]``
    (the unit's own ``fast_step`` where it has one, else ``step`` and ``outputs_into``/``outputs``)."""
    fast = getattr(u, "fast_step", None)
    bound = fast(rows, sl) if fast is not None else None
    if bound is not None:
        return bound
    advance = u.step
    into = getattr(u, "outputs_into", None)
    if into is not None:

        def step_into(t: float, h: float, i: int) -> None:
            advance(t, h)
            into(rows[i, sl])

        return step_into

    def step(t: float, h: float, i: int) -> None:
        advance(t, h)
        rows[i, sl] = u.outputs()

    return step


class FastSteps:
    """Steps of the fast path, buffered in blocks; :meth:`flush` before the general path runs."""

    def __init__(self, m: Master, records_t: list[float], records: list[np.ndarray], n_steps: int) -> None:
        self.m, self.records_t, self.records, self.n_steps = m, records_t, records, n_steps
        self.rows = np.empty((BLOCK, len(m._Y)))
        self.k0 = 0  # the first step of the block
        self.n = 0  # steps in the block (consecutive: the general path flushes it first)
        self.t0, self.h = m.settings.start_time, m.settings.step
        self.steppers = [_stepper(u, self.rows, m._yslice[u.name]) for u in m.stateful]

    def run(self, k: int, k_end: int) -> int:
        """Macro steps ``k .. k_end - 1`` (each from ``t0 + k h``), their outputs into the block's
        rows; returns ``k_end``."""
        t0, h, steppers = self.t0, self.h, self.steppers
        if not self.n:
            self.k0 = k
        i = self.n
        only = steppers[0] if len(steppers) == 1 else None
        while k < k_end:
            t = t0 + k * h
            if only is not None:
                only(t, h, i)
            else:
                for step in steppers:
                    step(t, h, i)
            k += 1
            i += 1
            self.n = i
            if i == BLOCK:
                self.flush()
                self.k0, i = k, 0
        return k_end

    def flush(self) -> None:
        """Check, record and account for the buffered steps."""
        n = self.n
        if not n:
            return
        m, s = self.m, self.m.settings
        ks = np.arange(self.k0, self.k0 + n)
        times = self.t0 + (ks + 1) * self.h  # the end of each step, t0 + k h as everywhere
        block = self.rows[:n]
        mag = np.abs(block)
        good = n
        if not mag.max(initial=0.0) <= s.blowup:  # NaN fails the comparison too
            good = int(np.argmax(~(mag.max(axis=1, initial=0.0) <= s.blowup)))
        c = m._n
        c.sweeps += good + (good < n)  # the failing step's sweep counts, as on the general path
        c.accepted += good
        if good:
            np.maximum(m._yscale.peak, mag[:good].max(axis=0), out=m._yscale.peak)
            c.smallest, c.largest = min(c.smallest, self.h), max(c.largest, self.h)
            end = ks[:good] + 1
            keep = (end % s.record_every == 0) | (end == self.n_steps)
            self.records_t.extend(times[:good][keep].tolist())
            self.records.extend(block[:good][keep].copy())  # rows of one copy
            m._Y[:] = block[good - 1]
            m._hist = [(float(times[good - 1]), m._Y.copy(), np.zeros(0))]
        t_bad = float(times[good]) if good < n else 0.0
        self.n = 0
        if good < n:
            m._Y[:] = block[good]
            m._check_stateful(t_bad)  # raises with the unit, the output and the time
            raise SimulationError("<master>", "<outputs>", t_bad, "output out of range")


__all__ = ["BLOCK", "FastSteps", "applies"]
