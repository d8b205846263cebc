"""The adaptive macro step of the master (docs/numerics.md, "Adaptive macro step").

Steps ``H = q · nq`` with the quantum ``q = step / 2^(J+1)``; step doubling (one
step of ``H`` against two of ``H/2``, every unit rolled back in between) or the
predictor estimate; a rejected step rolls every unit back and divides ``H`` by a
power of two; ``H`` doubles only where the time grid allows (and up to
``step_max``, rounded down to ``step / 2^c``), so the output grid
``t0 + k·step`` is hit exactly.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .errors import SimulationError

if TYPE_CHECKING:
    from .master import Master, _Step


def run_adaptive(self: Master, n_steps: int, records_t: list[float], records: list[np.ndarray]) -> str:
    s = self.settings
    J = max(0, math.ceil(math.log2(s.step / s.min_step()) - 1e-9))
    n_max = 2 ** (J + 1)  # quanta per output step
    q = s.step / n_max
    n_min = 2
    n_cap = n_max  # quanta of the largest step: step_max rounded down to step / 2^c
    if 0 < s.step_max < s.step:
        n_cap = max(n_min, n_max >> max(0, math.ceil(math.log2(s.step / s.step_max) - 1e-9)))
    m_end = n_steps * n_max
    p = s.extrapolation + (2 if s.error_estimate == "doubling" else 1)  # local order of the estimate
    nq = n_cap
    m = 0
    n = self._n
    while m < m_end:
        t = s.start_time + m * q
        H = nq * q
        hist_before = list(self._hist)
        saved = self._save()
        failure: SimulationError | None = None
        steps: list[tuple[float, _Step]] = []
        sweeps_before = n.sweeps
        try:
            if s.error_estimate == "doubling":
                big = self._advance(t, H)
                out_big = self._outputs_vector()
                self._restore(saved)
                t_half = s.start_time + (m + nq // 2) * q
                first = self._advance(t, H / 2)
                self._push(t_half, first)
                second = self._advance(t_half, H / 2)
                out = self._outputs_vector()
                ny = len(self._Y)
                err = max(
                    self._yscale.norm(out[:ny] - out_big[:ny], out[:ny], out_big[:ny]),
                    self._ascale.norm(out[ny:] - out_big[ny:], out[ny:], out_big[ny:]),
                )
                converged = big.converged and first.converged and second.converged
                steps = [(t_half, first), (t + H, second)]
            else:
                one = self._advance(t, H)
                err, converged = one.estimate, one.converged
                steps = [(t + H, one)]
        except SimulationError as exc:
            err, converged, failure = math.inf, False, exc
        if (err <= s.tolerance and converged) or nq <= n_min:
            self._discard(saved)
            if failure is not None:
                raise failure
            if err > s.tolerance:
                n.below_tolerance_failures += 1
                self.events.setdefault("tolerance_not_met_at_step_min", t + H)
            self._hist = hist_before
            for j, (t_acc, st) in enumerate(steps):
                last = j == len(steps) - 1
                self._accept(t_acc, H, st, count=last, estimate=err if last else 0.0)
            self._ascale.update(self._outputs_vector()[len(self._Y) :])
            m += nq
            t_now = s.start_time + m * q
            if self.monitors and self._watch(t_now):
                records_t.append(t_now)
                records.append(self._record())
                return "stopped"
            if m % n_max == 0:
                records_t.append(s.start_time + (m // n_max) * s.step)
                records.append(self._record())
            fac = 2.0 if err == 0 else 0.9 * (s.tolerance / err) ** (1.0 / p)
            if fac >= 2.0 and m % (2 * nq) == 0 and 2 * nq <= n_cap:
                nq *= 2
        else:
            self._restore(saved)
            self._discard(saved)
            self._hist = hist_before
            n.rejected += 1
            n.rejected_sweeps += n.sweeps - sweeps_before
            fac = 0.9 * (s.tolerance / err) ** (1.0 / p) if math.isfinite(err) else 0.25
            halvings = max(1, math.ceil(-math.log2(max(fac, 1e-6))))
            while halvings and nq > n_min:
                nq //= 2
                halvings -= 1
    return "ok"
