"""The feasible region of a guidance study and a hold study (cosim.study.feasible), on small
hand-made arrays with known answers."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from cosim.study.feasible import (
    FEASIBLE,
    NOT_GUIDED,
    TOO_HOT,
    TOO_WEAK,
    FeasibleRegion,
    feasible_region,
    hold_samples,
    limit_current,
)

T_LIMIT = 403.15  # [K], class B
F_REQUIRED = 5.0  # [N]
HOLD_TIME = np.array([0.0, 60.0, 120.0, 180.0])  # [s]
HOLD_CURRENTS = np.array([0.05, 0.1, 0.2, 0.4])  # [A]
# winding temperature [K] per hold current (rows) and sample (columns)
TEMPERATURE = np.array(
    [
        [300.0, 301.0, 302.0, 303.0],  # cool
        [300.0, 310.0, 320.0, 330.0],  # cool
        [300.0, 340.0, 390.0, 410.0],  # class B after 2 min (a 1 min hold is fine, 3 min is not)
        [300.0, 420.0, 450.0, 460.0],  # class B within the first minute
    ]
)
# attraction on the target [N]; the t = 0 sample (before the grasp) does not count
ATTRACTION = np.array(
    [
        [0.0, 1.0, 1.0, 1.0],  # too weak
        [0.0, 4.0, 6.0, 6.0],  # too weak: the weakest attraction over the hold is 4 N
        [0.0, 8.0, 8.0, 8.0],
        [0.0, 20.0, 20.0, 20.0],
    ]
)
CURRENTS = np.array([0.1, 0.2, 0.4])  # [A] guidance grid (a subset of the hold currents)
OFFSETS = np.array([0.02, 0.03, 0.04])  # [m]
GUIDED = np.array([[True, True, True], [False, True, False], [False, False, False]])  # [offset, current]


def _region(**changes: Any) -> FeasibleRegion:
    """The region of the hand-made studies above, with some inputs replaced."""
    args: dict[str, Any] = {
        "guided": GUIDED,
        "currents": CURRENTS,
        "offsets": OFFSETS,
        "hold_currents": HOLD_CURRENTS,
        "hold_time": HOLD_TIME,
        "temperature": TEMPERATURE,
        "attraction": ATTRACTION,
        "holds": [60.0, 180.0],
        "temperature_limit": T_LIMIT,
        "holding_force": F_REQUIRED,
    }
    return feasible_region(**(args | changes))


def test_categories_of_hand_made_designs() -> None:
    r = _region()
    # 1 min hold: 0.1 A holds with 4 N < 5 N, 0.2 A is feasible, 0.4 A overheats
    expected_1min = [[TOO_WEAK, FEASIBLE, TOO_HOT], [NOT_GUIDED, FEASIBLE, NOT_GUIDED], [NOT_GUIDED] * 3]
    # 3 min hold: 0.2 A reaches class B as well
    expected_3min = [[TOO_WEAK, TOO_HOT, TOO_HOT], [NOT_GUIDED, TOO_HOT, NOT_GUIDED], [NOT_GUIDED] * 3]
    assert r.category.shape == (2, 3, 3)
    np.testing.assert_array_equal(r.category, [expected_1min, expected_3min])
    # not guided, and the hold would fail as well (0.1 A too weak, 0.4 A too hot; 0.2 A too hot for 3 min)
    np.testing.assert_array_equal(
        r.hold_fails,
        [
            [[False] * 3, [True, False, True], [True, False, True]],
            [[False] * 3, [True, False, True], [True, True, True]],
        ],
    )
    np.testing.assert_array_equal(r.feasible[0], [[False, True, False], [False, True, False], [False] * 3])
    assert not r.feasible[1].any()


def test_window_reach_and_summary() -> None:
    r = _region()
    assert r.window(0) == (0.2, 0.2)
    assert r.reach(0) == 0.03
    assert (
        r.summary(0)
        == "hold 1 min: feasible currents on the grid 0.2 to 0.2 A, offsets up to 30 mm; 2 of 9 cells"
    )
    assert all(math.isnan(x) for x in (*r.window(1), r.reach(1)))
    assert r.summary(1) == "hold 3 min: no feasible cell"


def test_limit_currents_interpolate_linearly_between_hold_currents() -> None:
    r = _region()
    # peaks over 1 min: 340 K at 0.2 A, 420 K at 0.4 A; over 3 min: 330 K at 0.1 A, 410 K at 0.2 A
    assert r.hot_current == pytest.approx(
        [0.2 + 0.2 * (T_LIMIT - 340) / 80, 0.1 + 0.1 * (T_LIMIT - 330) / 80]
    )
    # weakest attraction 4 N at 0.1 A, 8 N at 0.2 A
    assert r.weak_current == pytest.approx(0.125)


def test_hot_and_weak_guided_design_counts_as_hot_and_limits_are_inclusive() -> None:
    # the 0.1 A case reaches exactly the limit (hot) and holds with exactly the force (holds)
    temperature = TEMPERATURE.copy()
    temperature[1, 1] = T_LIMIT
    attraction = ATTRACTION.copy()
    attraction[1, 1:] = F_REQUIRED
    r = _region(temperature=temperature, attraction=attraction, holds=[60.0])
    assert r.category[0, 0, 0] == TOO_HOT
    # both hot and too weak: too hot
    attraction[1, 1:] = 0.5 * F_REQUIRED
    r = _region(temperature=temperature, attraction=attraction, holds=[60.0])
    assert r.category[0, 0, 0] == TOO_HOT
    # cool again: too weak
    r = _region(attraction=attraction, holds=[60.0])
    assert r.category[0, 0, 0] == TOO_WEAK


def test_analytic_thermal_limit_of_a_first_order_winding() -> None:
    # first-order winding at a fixed resistance: T(t) = T_amb + R_th R i^2 (1 - exp(-t / tau)), so a hold
    # of duration D reaches T_LIMIT from i* = sqrt((T_LIMIT - T_amb) / (R_th R (1 - exp(-D / tau))));
    # the attraction c i is linear, so the least holding current F / c is exact on the grid
    t_amb, r_th, resistance, tau, c = 293.15, 30.0, 25.0, 630.0, 40.0  # [K], [K/W], [Ohm], [s], [N/A]
    t = np.linspace(0.0, 3600.0, 721)  # [s]
    currents = np.round(np.arange(0.01, 0.8001, 0.005), 6)  # [A]
    temperature = t_amb + r_th * resistance * currents[:, None] ** 2 * (1 - np.exp(-t / tau))
    attraction = c * currents[:, None] * np.ones_like(t)
    holds = np.array([300.0, 1200.0, 3600.0])  # [s]
    guidance = currents[::10]
    r = feasible_region(
        guided=np.ones((1, len(guidance)), dtype=bool),
        currents=guidance,
        offsets=np.array([0.027]),
        hold_currents=currents,
        hold_time=t,
        temperature=temperature,
        attraction=attraction,
        holds=holds,
        temperature_limit=T_LIMIT,
        holding_force=F_REQUIRED,
    )
    i_star = np.sqrt((T_LIMIT - t_amb) / (r_th * resistance * (1 - np.exp(-holds / tau))))
    # linear interpolation of a convex i^2 on a 5 mA grid: well within 0.1 %
    assert r.hot_current == pytest.approx(i_star, rel=1e-3)
    assert r.weak_current == pytest.approx(F_REQUIRED / c, rel=1e-12)
    for k in range(len(holds)):
        hot = guidance >= i_star[k]
        weak = guidance < F_REQUIRED / c
        expected = np.where(hot, TOO_HOT, np.where(weak, TOO_WEAK, FEASIBLE))
        np.testing.assert_array_equal(r.category[k, 0], expected)


def test_limit_current_is_nan_when_never_reached_or_reached_at_the_lowest_current() -> None:
    x = np.array([0.1, 0.2, 0.3])
    assert math.isnan(limit_current(x, np.array([1.0, 2.0, 3.0]), 4.0))
    assert math.isnan(limit_current(x, np.array([5.0, 6.0, 7.0]), 4.0))
    assert limit_current(x, np.array([1.0, 2.0, 3.0]), 3.0) == pytest.approx(0.3)
    assert limit_current(x, np.array([1.0, 2.0, 3.0]), 2.5) == pytest.approx(0.25)


def test_hold_samples() -> None:
    np.testing.assert_array_equal(hold_samples(HOLD_TIME, [60.0, 60.0 + 1e-10, 61.0, 0.0]), [1, 1, 2, 0])
    with pytest.raises(ValueError, match="longer than the hold study"):
        hold_samples(HOLD_TIME, [181.0])


def test_hold_study_must_contain_every_guidance_current() -> None:
    with pytest.raises(ValueError, match="must contain every current of the guidance study"):
        _region(currents=np.array([0.1, 0.3, 0.4]))
