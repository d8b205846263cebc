"""``cosim design`` end to end on a small region: the chosen design is verified by co-simulation
through the study runner (100 % success, the criterion agreeing on the stated fraction), and its
parameter sets and scene load as they are (docs/design.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cosim
from cosim.config import params
from cosim.config import scene as scene_mod

pytestmark = pytest.mark.slow

SPEC = """
[design]
name = "tiny"
scene = "guidance"

[region]
offsets = { value = [[25, 10, 4], [27, 12, 6]], unit = "mm" }

[variables]
grades = ["N52"]
magnet_size = "catalogue"
magnet_diameter = { min = 10, max = 10, unit = "mm" }
magnet_height = { min = 5, max = 5, unit = "mm" }
turns = { min = 100, max = 2000 }
wire = "catalogue"
wire_diameter = { min = 0.1, max = 0.5, unit = "mm" }
core_diameter = { min = 5, max = 15, unit = "mm" }
core_length = { min = 8, max = 25, unit = "mm" }
current = { min = 0.02, max = 1.0, unit = "A" }

[constraints]
insulation_class = "B"
hold = { value = 60, unit = "s" }
duty = 0.25
supply_voltage = { value = 12, unit = "V" }
fingertip_mass = { value = 60, unit = "g" }
outer_diameter = { value = 25, unit = "mm" }
length = { value = 25, unit = "mm" }
margin = 0.2

[objective]
optimise = "mass"

[verify]
design = "points"
stop_time = { value = 0.2, unit = "s" }
workers = 1
agreement = 0.5
baseline = false
"""


@pytest.fixture(scope="module")
def designed(tmp_path_factory: pytest.TempPathFactory) -> tuple[xr.Dataset, Path]:
    out = tmp_path_factory.mktemp("design")
    spec = out / "tiny.toml"
    spec.write_text(SPEC)
    return cosim.design(spec, out=out / "result"), out / "result"


def test_verified_design_closes_every_point(designed: tuple[xr.Dataset, Path]) -> None:
    ds, _ = designed
    checks = ds["check_design"].values == "design"
    assert checks.sum() == 2
    assert np.all(ds["cosim_success"].values[checks] == 1), json.loads(ds.attrs["disagreements"])
    agree = float(np.mean(ds["cosim_success"].values[checks] == ds["predicted_success"].values[checks]))
    assert agree >= ds.attrs["agreement_required"]
    assert ds.attrs["verified"] == 1
    k = int(ds.attrs["chosen_index"])
    m = {v: float(ds[v].values[k]) for v in ("mass", "margin", "T_peak", "voltage")}
    assert m["margin"] >= 0.2 - 1e-6 and m["mass"] <= 0.060 + 1e-9
    # the limits hold to IPOPT's tolerance on the normalised constraints (value/limit - 1 <= 1e-6)
    assert m["T_peak"] <= ds.attrs["temperature_limit"] * (1 + 1e-6) and m["voltage"] <= 12 * (1 + 1e-6)
    assert ds["turns"].values[k] == round(ds["turns"].values[k])  # rounded to whole turns
    assert ds["mass"].attrs["units"] == "kg" and ds["contact_time"].attrs["units"] == "s"


def test_outputs_load_as_they_are(designed: tuple[xr.Dataset, Path]) -> None:
    ds, out = designed
    coil = params.load(str(out / "design_coil.toml"), "coil")
    k = int(ds.attrs["chosen_index"])
    assert coil.values["mass"] == pytest.approx(float(ds["mass"].values[k]), rel=1e-12)
    assert params.load(str(out / "design_magnet.toml"), "permanent_magnet").values[
        "diameter"
    ] == pytest.approx(0.01)
    sc = scene_mod.load(out / "design_scene.toml")
    assert sc.parts["coil"]["drive"] == "current"
    assert sc.parts["coil"]["current"] == pytest.approx(float(ds["current"].values[k]), rel=1e-12)
    assert (out / "design.png").stat().st_size > 0 and (out / "design.h5").exists()
