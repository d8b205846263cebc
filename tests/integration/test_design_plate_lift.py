"""``cosim design`` for a movable object: the palm coil and current that lift the non-contact
scene's plate for every object mass of a range, verified by co-simulation, and the lift
criterion's threshold mass against co-simulation (docs/design.md, "Object-mass ranges")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cosim

pytestmark = pytest.mark.slow

SPEC = Path(__file__).resolve().parents[2] / "designs" / "plate_lift.toml"


@pytest.fixture(scope="module")
def designed(tmp_path_factory: pytest.TempPathFactory) -> tuple[xr.Dataset, Path]:
    out = tmp_path_factory.mktemp("design_plate")
    spec = out / "spec.toml"
    spec.write_text(SPEC.read_text().replace("agreement = 0.8", "agreement = 0.8\nworkers = 1"))
    return cosim.design(spec, out=out / "result"), out / "result"


def test_lift_design_is_verified_over_the_mass_range(designed: tuple[xr.Dataset, Path]) -> None:
    ds, _ = designed
    checks = ds["check_design"].values == "design"
    np.testing.assert_allclose(ds["check_mass"].values[checks], [0.004, 0.008], rtol=1e-12)
    assert ds.attrs["verified"] == 1 and np.all(ds["cosim_success"].values[checks] == 1)
    k = int(ds.attrs["chosen_index"])
    assert ds["margin"].values[k] >= 0.2 - 1e-6 and ds["T_peak"].values[k] <= 403.15 * (1 + 1e-6)


def test_lift_threshold_mass_matches_cosimulation(designed: tuple[xr.Dataset, Path]) -> None:
    """The static lift condition F(gap) > m g is exact for the quasi-static lift (the pull only
    grows as the gap closes): the written scene lifts 0.95 of the threshold mass, not 1.05."""
    ds, out = designed
    checks = ds["check_design"].values == "design"
    m, margin = ds["check_mass"].values[checks], ds["predicted_margin"].values[checks]
    threshold = float(m[0] * (1 + margin[0]))  # F / g
    assert threshold == pytest.approx(float(m[1] * (1 + margin[1])), rel=1e-12)
    lifted = {}
    for f in (0.95, 1.05):
        run = cosim.run(
            out / "design_scene.toml", overrides={"parts.plate.params.mass": f"{f * threshold} kg"}
        )
        assert run.attrs["status"] == "ok"
        lifted[f] = bool(run["lift"])
    assert lifted == {0.95: True, 1.05: False}
