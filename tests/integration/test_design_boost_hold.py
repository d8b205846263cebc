"""``cosim design`` of a boost-then-hold schedule under the soft-iron core law, verified by
co-simulation: the scene it writes drives the coil through the driver FMU, the tip is captured
during the boost and still touches the target at the stop time, after the ramp to the hold
current (docs/design.md, "Current schedule")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cosim
from cosim.config import scene as scene_mod

pytestmark = pytest.mark.slow

SPEC = Path(__file__).resolve().parents[2] / "designs" / "guidance_boost_hold.toml"


@pytest.fixture(scope="module")
def designed(tmp_path_factory: pytest.TempPathFactory) -> tuple[xr.Dataset, Path]:
    out = tmp_path_factory.mktemp("design_schedule")
    spec = out / "spec.toml"
    spec.write_text(SPEC.read_text().replace("agreement = 0.8", "agreement = 0.8\nworkers = 1"))
    return cosim.design(spec, out=out / "result"), out / "result"


def test_scheduled_design_is_verified_by_cosimulation(designed: tuple[xr.Dataset, Path]) -> None:
    ds, out = designed
    k = int(ds.attrs["chosen_index"])
    assert ds["hold_current"].values[k] < 0.5 * ds["current"].values[k]
    assert ds["boost_time"].values[k] == pytest.approx(0.3, rel=1e-6)  # least energy: the shortest boost
    checks = ds["check_design"].values == "design"
    assert checks.sum() == 1 and ds.attrs["verified"] == 1
    ct = ds["contact_time"].values[checks]
    assert np.all(ct < ds["boost_time"].values[k])  # captured during the boost ...
    assert np.all(ds["cosim_success"].values[checks] == 1)  # ... and still touching at 0.5 s
    sc = scene_mod.load(out / "design_scene.toml")
    assert sc.parts["coil"]["drive"] == "connected" and sc.parts["coil"]["core_law"] == "soft_iron"
    assert (out / "design_driver.fmu").stat().st_size > 0
