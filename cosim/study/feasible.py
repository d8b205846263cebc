"""The feasible region of a guidance study combined with a hold study (notebook 05).

Two grid studies (docs/studies.md) decide whether a design works:

1. *guidance*: coil current x offset of the target; its ``success`` variable says whether the
   fingertip was guided onto the target (contact within the time limit, winding below its
   limit during the approach);
2. *hold*: coil current, the coil and the target at contact for a long hold; its time series
   give the winding temperature and the attraction on the target over the hold.

A design (current, offset) is *feasible* for a hold of duration ``D`` when it is guided
(study 1) and, at the same current (study 2), the peak winding temperature over the first
``D`` of the hold stays *below* the limit (``peak < temperature_limit``; reaching it fails) and
the weakest attraction over the hold is *at least* the required force.  The approach warms
the winding by a fraction of a kelvin, so the hold is taken to start at the hold study's
initial (ambient) temperature.

Each design gets one category (:data:`FEASIBLE`, :data:`TOO_HOT`, :data:`TOO_WEAK`,
:data:`NOT_GUIDED`); a guided design that both overheats and holds too weakly is
:data:`TOO_HOT`.  Everything here is a pure function of arrays (no I/O, no plotting).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cosim.core.events import crossing

FEASIBLE, TOO_HOT, TOO_WEAK, NOT_GUIDED = 0, 1, 2, 3
"""The categories of a design, in the order of the notebook's colour map."""
CATEGORY_NAMES = (
    "feasible",
    "guided, hold above the temperature limit",
    "guided, holds too weakly",
    "not guided",
)
"""Description of each category, indexed by the category."""


def hold_samples(times: np.ndarray, holds: Sequence[float] | np.ndarray) -> np.ndarray:
    """The index of the first sample of ``times`` [s] at or after each hold duration ``holds``
    [s] (within 1 ns): the peak over a hold of duration ``D`` is the largest sample up to it.

    Raises ``ValueError`` for a hold longer than the samples."""
    times = np.asarray(times, dtype=float)
    durations = np.asarray(holds, dtype=float)
    n = np.searchsorted(times, durations - 1e-9)
    if np.any(n >= len(times)):
        longest = float(durations[int(np.argmax(n))])
        raise ValueError(f"a hold of {longest:g} s is longer than the hold study ({times[-1]:g} s)")
    return n


def limit_current(currents: np.ndarray, values: np.ndarray, level: float) -> float:
    """The current [A] at which ``values`` (one per current of the ascending grid ``currents``
    [A], e.g. a peak temperature [K] or a holding force [N]) first reaches ``level`` (same unit
    as ``values``), interpolated linearly between the two currents that bracket it
    (:func:`cosim.core.events.crossing`, direction up).

    NaN if no current reaches ``level``, and also if the lowest current already does (the
    limit is then not on the grid)."""
    c = crossing(currents, values, level, "up")
    return c.time if c.index > 0 else math.nan


@dataclass(frozen=True)
class FeasibleRegion:
    """The designs of the guidance grid, classified for each hold duration.

    Arrays are indexed ``[hold, offset, current]`` (``category``, ``hold_fails``) or ``[hold]``.
    """

    holds: np.ndarray  # (n_holds,) [s] hold durations
    currents: np.ndarray  # (n_currents,) [A] guidance currents
    offsets: np.ndarray  # (n_offsets,) [m] guidance offsets
    category: np.ndarray  # (n_holds, n_offsets, n_currents) int: FEASIBLE .. NOT_GUIDED
    hold_fails: np.ndarray  # (n_holds, n_offsets, n_currents) bool: not guided, and the hold fails too
    hot_current: np.ndarray  # (n_holds,) [A] least current reaching the temperature limit (limit_current)
    weak_current: float  # [A] least current holding with the required force (limit_current)

    @property
    def feasible(self) -> np.ndarray:
        """(n_holds, n_offsets, n_currents) bool: the feasible designs."""
        return np.asarray(self.category == FEASIBLE)

    def window(self, k: int) -> tuple[float, float]:
        """(lowest, highest) guidance current [A] with a feasible design for hold ``k``; NaN if none."""
        ok = self.currents[self.feasible[k].any(axis=0)]
        return (float(ok.min()), float(ok.max())) if ok.size else (math.nan, math.nan)

    def reach(self, k: int) -> float:
        """The largest offset [m] with a feasible design for hold ``k``; NaN if none."""
        ok = self.offsets[self.feasible[k].any(axis=1)]
        return float(ok.max()) if ok.size else math.nan

    def summary(self, k: int) -> str:
        """One line on hold ``k``: the feasible current window, reach in offset and cell count."""
        feasible = self.feasible[k]
        head = f"hold {self.holds[k] / 60:g} min: "
        if not feasible.any():
            return head + "no feasible cell"
        lo, hi = self.window(k)
        return (
            head
            + f"feasible currents on the grid {lo:g} to {hi:g} A, offsets up to {self.reach(k) * 1e3:g} mm; "
            f"{int(feasible.sum())} of {feasible.size} cells"
        )


def _hold_columns(currents: np.ndarray, hold_currents: np.ndarray) -> np.ndarray:
    """For each guidance current, the index of the nearest hold-study current (which must match it)."""
    col = np.argmin(np.abs(hold_currents[None, :] - currents[:, None]), axis=1)
    if not np.allclose(hold_currents[col], currents):
        raise ValueError("the hold study must contain every current of the guidance study")
    return col


def feasible_region(
    *,
    guided: np.ndarray,
    currents: np.ndarray,
    offsets: np.ndarray,
    hold_currents: np.ndarray,
    hold_time: np.ndarray,
    temperature: np.ndarray,
    attraction: np.ndarray,
    holds: Sequence[float] | np.ndarray,
    temperature_limit: float,
    holding_force: float,
) -> FeasibleRegion:
    """Classify every design of the guidance grid for each hold duration (module docstring).

    ``guided`` (n_offsets, n_currents) bool: study 1's ``success == 1``; ``currents``
    (n_currents,) [A] and ``offsets`` (n_offsets,) [m]: its grid.  ``hold_currents`` (m,) [A],
    ascending, must contain every guidance current; ``hold_time`` (nt,) [s] from 0;
    ``temperature`` (m, nt) [K]: the winding temperature; ``attraction`` (m, nt) [N]: the
    magnetic force on the target towards the coil (study 2).  ``holds`` [s]: the hold
    durations; ``temperature_limit`` [K] (e.g. class B) and ``holding_force`` [N]: the
    requirements.  The attraction is required over the whole hold (``t > 0``), whatever ``D``.
    """
    guided = np.asarray(guided, dtype=bool)
    currents = np.asarray(currents, dtype=float)
    hold_currents = np.asarray(hold_currents, dtype=float)
    hold_time = np.asarray(hold_time, dtype=float)
    col = _hold_columns(currents, hold_currents)
    ends = hold_samples(hold_time, holds)
    peak = np.maximum.accumulate(np.asarray(temperature, dtype=float), axis=1)[:, ends]  # (m, n_holds) [K]
    holding = np.min(np.asarray(attraction, dtype=float)[:, hold_time > 0], axis=1)  # (m,) [N]
    hot = (peak[col] >= temperature_limit).T[:, None, :]  # (n_holds, 1, n_currents)
    weak = holding[col] < holding_force  # (n_currents,)
    category = np.where(~guided, NOT_GUIDED, np.where(hot, TOO_HOT, np.where(weak, TOO_WEAK, FEASIBLE)))
    return FeasibleRegion(
        holds=np.asarray(holds, dtype=float),
        currents=currents,
        offsets=np.asarray(offsets, dtype=float),
        category=category,
        hold_fails=~guided & (hot | weak),
        hot_current=np.array(
            [limit_current(hold_currents, peak[:, k], temperature_limit) for k in range(len(ends))]
        ),
        weak_current=limit_current(hold_currents, holding, holding_force),
    )
