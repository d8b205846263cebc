"""Crossing times on a sampled signal: the one definition of "when did it happen".

Every reported event time in cosim (contact, a temperature limit, a voltage
ceiling, landing) is the first time a sampled signal ``y(t)`` *reaches* a level,
found by linear interpolation between the two samples that bracket it:

* ``direction="down"``: the first sample with ``y <= level`` (a gap closing to 0);
* ``direction="up"``: the first sample with ``y >= level`` (a temperature reaching its limit).

If the very first sample already satisfies the condition the event is at ``t[0]``
(weight 0 on that sample); if no sample does, there is no event (NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

Direction = Literal["up", "down"]


@dataclass(frozen=True)
class Crossing:
    """Where a sampled signal first reaches a level.

    ``index`` is the first sample that satisfies the condition (``-1``: never) and
    ``weight`` the fraction of the way from sample ``index - 1`` to ``index`` at which the
    straight line between them reaches the level (1 at ``index``; 0 when ``index == 0``).
    """

    index: int
    weight: float
    time: float

    @property
    def found(self) -> bool:
        return self.index >= 0

    def interpolate(self, values: np.ndarray) -> float:
        """``values`` (same samples as the signal) linearly interpolated at the crossing; NaN if none."""
        if not self.found:
            return math.nan
        if self.index == 0:
            return float(values[0])
        a, b = float(values[self.index - 1]), float(values[self.index])
        return a + self.weight * (b - a)


NO_CROSSING = Crossing(-1, math.nan, math.nan)


def crossing(t: np.ndarray, y: np.ndarray, level: float = 0.0, direction: Direction = "down") -> Crossing:
    """The first crossing of ``level`` [unit of y] by the samples ``y`` at times ``t`` [s].

    ``t`` and ``y`` are 1-D arrays of the same length.  See the module docstring for the rule.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if direction == "down":
        hit = np.flatnonzero(y <= level)
    elif direction == "up":
        hit = np.flatnonzero(y >= level)
    else:
        raise ValueError(f"direction must be 'up' or 'down', got {direction!r}")
    if not hit.size:
        return NO_CROSSING
    k = int(hit[0])
    if k == 0:
        return Crossing(0, 0.0, float(t[0]))
    y0, y1 = float(y[k - 1]), float(y[k])
    w = (level - y0) / (y1 - y0)
    return Crossing(k, w, float(t[k - 1] + (t[k] - t[k - 1]) * w))


def first_crossing(t: np.ndarray, y: np.ndarray, level: float = 0.0, direction: Direction = "down") -> float:
    """The time [s] of :func:`crossing`; NaN if ``y`` never reaches ``level``."""
    return crossing(t, y, level, direction).time


def contact_time(t: np.ndarray, gap: np.ndarray) -> float:
    """First time [s] the gap [m] reaches 0 (linear interpolation), NaN if never."""
    return first_crossing(t, gap, 0.0, "down")
