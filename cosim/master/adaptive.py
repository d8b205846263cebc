"""The adaptive macro step of the master (docs/numerics.md, "Adaptive macro step").

Steps ``H = q · nq`` with the quantum ``q = step / 2^(J+1)``; step doubling (one
step of ``H`` against two of ``H/2``, every unit rolled back in between) or the
predictor estimate; a rejected step rolls every unit back and divides ``H`` by a
power of two; ``H`` doubles only where the time grid allows (and up to
``step_max``, rounded down to ``step / 2^c``), so the output grid
``t0 + k·step`` is hit exactly.

This module holds the step-size arithmetic (:func:`grid`, :func:`grow`, :func:`shrink`) and the
loop (:func:`run`) over the master's own state: its units, history and counters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from cosim.errors import SimulationError

if TYPE_CHECKING:
    from cosim.master.master import Master, _Step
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
    order = (s.extrapolation or 0) + (2 if s.error_estimate == "doubling" else 1)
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


def _attempt(m: Master, t: float, H: float, t_half: float, saved: dict[str, Any]) -> Attempt:
    """Try one step of ``H`` from ``t`` (``t_half``: its midpoint on the grid; ``saved``: the
    units' states at ``t``)."""
    s = m.settings
    try:
        if s.error_estimate == "doubling":
            big = m._advance(t, H)
            out_big = m._outputs_vector()
            m._restore(saved)
            first = m._advance(t, H / 2)
            m._push(t_half, first)
            second = m._advance(t_half, H / 2)
            out = m._outputs_vector()
            ny = len(m._Y)
            err = max(
                m._yscale.norm(out[:ny] - out_big[:ny], out[:ny], out_big[:ny]),
                m._ascale.norm(out[ny:] - out_big[ny:], out[ny:], out_big[ny:]),
            )
            converged = big.converged and first.converged and second.converged
            attempt = Attempt(err, converged, None, [(t_half, first), (t + H, second)])
        else:
            one = m._advance(t, H)
            attempt = Attempt(one.estimate, one.converged, None, [(t + H, one)])
    except SimulationError as exc:
        attempt = Attempt(math.inf, False, exc, [])
    return attempt


def run(m: Master, n_steps: int, records_t: list[float], records: list[np.ndarray]) -> str:
    """The adaptive run of ``m`` over ``n_steps`` output steps, recording on the output grid;
    returns the status (``ok`` or ``stopped`` by a limit monitor)."""
    s = m.settings
    g = grid(s)
    m_end = n_steps * g.n_max
    nq, mq = g.n_cap, 0
    n = m._n
    while mq < m_end:
        t = s.start_time + mq * g.q
        H = nq * g.q
        hist_before = list(m._hist)
        saved = m._save()
        sweeps_before = n.sweeps
        a = _attempt(m, t, H, s.start_time + (mq + nq // 2) * g.q, saved)
        if (a.err <= s.tolerance and a.converged) or nq <= g.n_min:
            m._discard(saved)
            if a.failure is not None:
                raise a.failure
            _accept_attempt(m, t, H, a, hist_before)
            mq += nq
            t_now = s.start_time + mq * g.q
            if m.monitors and m._watch(t_now):
                records_t.append(t_now)
                records.append(m.record())
                return "stopped"
            if mq % g.n_max == 0:
                records_t.append(s.start_time + (mq // g.n_max) * s.step)
                records.append(m.record())
            nq = grow(nq, mq, a.err, s.tolerance, g)
        else:
            m._restore(saved)
            m._discard(saved)
            m._hist = hist_before
            n.rejected += 1
            n.rejected_sweeps += n.sweeps - sweeps_before
            nq = shrink(nq, a.err, s.tolerance, g)
    return "ok"


def _accept_attempt(m: Master, t: float, H: float, a: Attempt, hist_before: list[Any]) -> None:
    """Accept the attempted step's sub-steps (counting the step once, with its estimate)."""
    if a.err > m.settings.tolerance:
        m._n.below_tolerance_failures += 1
        m.events.setdefault("tolerance_not_met_at_step_min", t + H)
    m._hist = hist_before
    for j, (t_acc, st) in enumerate(a.steps):
        last = j == len(a.steps) - 1
        m._accept(t_acc, H, st, count=last, estimate=a.err if last else 0.0)
    m._ascale.update(m._outputs_vector()[len(m._Y) :])
