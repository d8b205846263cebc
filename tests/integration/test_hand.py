"""The pre-grasp hand-shaping scene (models/scenes/hand_shaping.toml): three fingers of the hand
part, one supply, the ring coil wired reversed: index and middle adduct, middle and ring abduct."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from cosim_models import SCENES_DIR

import cosim
from cosim.config import scene

pytestmark = pytest.mark.slow


def _distance(ds, a: str, b: str) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.linalg.norm(ds[f"hand_{a}__tip_position"].values - ds[f"hand_{b}__tip_position"].values, axis=1)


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


def test_the_hand_part_is_the_three_fingers_written_out() -> None:
    """The scene as it was before the hand part: three finger tables written by hand (the same
    finger set, pressure, bases and coil axis).  Every output agrees to 1e-12 of its scale."""
    raw = tomllib.loads((SCENES_DIR / "hand_shaping.toml").read_text())
    del raw["parts"]["hand"]
    for finger, y in (("index", 28), ("middle", 0), ("ring", -28)):
        raw["parts"][f"hand_{finger}"] = {
            "type": "finger",
            "parameters": "pneuflex_abduction",
            "pressure": {"value": 10, "unit": "kPa"},
            "base": {"value": [0, y, 0], "unit": "mm"},
            "axis_local": {"value": [0, 1, 0], "unit": "1"},
        }
    by_hand = cosim.run(scene.from_dict(raw, "written_out.toml"), stop_time=0.04)
    with_part = cosim.run("hand_shaping", stop_time=0.04)
    assert set(by_hand.data_vars) == set(with_part.data_vars)
    for name in by_hand.data_vars:
        a, b = np.asarray(by_hand[name].values, float), np.asarray(with_part[name].values, float)
        scale = max(float(np.nanmax(np.abs(a))) if a.size else 0.0, 1e-300)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * scale, err_msg=name)
