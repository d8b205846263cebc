"""The pre-grasp hand-shaping scene (models/scenes/hand_shaping.toml): three fingers, one supply,
the ring coil wired reversed: index and middle adduct, middle and ring abduct."""

from __future__ import annotations

import math

import numpy as np
import pytest

import cosim

pytestmark = pytest.mark.slow


def _distance(ds, a: str, b: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.linalg.norm(ds[f"{a}__tip_position"].values - ds[f"{b}__tip_position"].values, axis=1)


def test_chosen_pairs_adduct_and_abduct() -> None:
    on = cosim.run("hand_shaping", stop_time=0.04)
    assert on.attrs["status"] == "ok", on.attrs["message"]
    assert math.isfinite(float(on["contact_time"]))  # index and middle close
    spread_on = _distance(on, "middle", "ring")
    # Newton's third law over the three magnetic elements, every sample
    total = sum(on[f"magnetics__coil_{f}_magnetic_force"].values for f in ("index", "middle", "ring"))
    scale = np.abs(on["magnetics__coil_index_magnetic_force"].values).max()
    assert np.abs(total).max() <= 1e-12 * scale
    # what the reversed ring coil does: with it off the ring only follows the middle finger's pull
    off = cosim.run("hand_shaping", overrides={"parts.coil_ring.voltage": "0 V"}, stop_time=0.04)
    spread_off = _distance(off, "middle", "ring")
    assert spread_on[0] == pytest.approx(0.028, abs=1e-3)
    assert spread_on[-1] > spread_off[-1] + 5e-3  # the repulsion spreads middle and ring by > 5 mm more
    assert spread_off[-1] > spread_off[0]  # even unpowered the ring falls behind the adducting middle
