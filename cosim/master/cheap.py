"""The master's per-step fast path for cheap, unconnected units (benchmarks/bench_cheap_units.py).

When a fixed-step run has nothing to couple (no connections, no inputs, no algebraic units, no
limit monitors) and uses the explicit coupling with the zero-order hold, a macro step is: step
every unit and read its outputs.  :class:`FastSteps` does exactly that per step, writing the
outputs straight into a block of recorded rows (``outputs_into`` where a unit has it), and does
the bookkeeping once per block of :data:`BLOCK` steps: the divergence check (the first bad row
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


def _reader(u: Any, rows: np.ndarray, sl: slice) -> Callable[[int], None]:
    """``read(i)``: the outputs of ``u`` into ``rows[i, sl]`` (``outputs_into`` where it has one)."""
    into = getattr(u, "outputs_into", None)
    if into is not None:
        return lambda i: into(rows[i, sl])

    def read(i: int) -> None:
        rows[i, sl] = u.outputs()

    return read


class FastSteps:
    """Steps of the fast path, buffered in blocks; :meth:`flush` before the general path runs."""

    def __init__(self, m: Master, records_t: list[float], records: list[np.ndarray], n_steps: int) -> None:
        self.m, self.records_t, self.records, self.n_steps = m, records_t, records, n_steps
        self.rows = np.empty((BLOCK, len(m._Y)))
        self.ks: list[int] = []
        self.h = m.settings.step
        self.calls: list[tuple[Callable[[float, float], None], Callable[[int], None]]] = []
        rows = self.rows
        for u in m.stateful:
            sl = m._yslice[u.name]
            fast = getattr(u, "fast_calls", None)
            bound = fast(rows, sl) if fast is not None else None
            if bound is None:  # the protocol: step, then outputs into row i
                bound = (u.step, _reader(u, rows, sl))
            self.calls.append(bound)

    def step(self, k: int, t: float) -> None:
        """Macro step ``k`` from ``t``, its outputs into the next row of the block."""
        ks = self.ks
        i = len(ks)
        h = self.h
        for advance, read in self.calls:
            advance(t, h)
            read(i)
        ks.append(k)
        if i + 1 == BLOCK:
            self.flush()

    def flush(self) -> None:
        """Check, record and account for the buffered steps."""
        n = len(self.ks)
        if not n:
            return
        m, s = self.m, self.m.settings
        t0, h = s.start_time, s.step
        times = [t0 + (k + 1) * h for k in self.ks]  # the end of each step, t0 + k h as everywhere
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
            every = s.record_every
            for j in range(good):
                k = self.ks[j]
                if (k + 1) % every == 0 or k + 1 == self.n_steps:
                    self.records_t.append(times[j])
                    self.records.append(block[j].copy())
            m._Y[:] = block[good - 1]
            m._hist = [(times[good - 1], m._Y.copy(), np.zeros(0))]
        t_bad = times[good] if good < n else 0.0
        self.ks.clear()
        if good < n:
            m._Y[:] = block[good]
            m._check_stateful(t_bad)  # raises with the unit, the output and the time
            raise SimulationError("<master>", "<outputs>", t_bad, "output out of range")


__all__ = ["BLOCK", "FastSteps", "applies"]
