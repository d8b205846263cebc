"""The paper's scenes (README, "The paper's scenes"): each claim checked against the physics, with tolerances."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from cosim_models import MU0
from cosim_models.magnetics import cylinder_volume, electromagnet_moment, permanent_magnet_moment

import cosim
from cosim.analysis import calibrate
from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.errors import InputError
from cosim.parts import plate as plate_part

pytestmark = pytest.mark.slow


# ---------------------------------------------------------------- funnel (eq. 1, Fig. 1)
def test_funnel_energy_falls_and_ends_at_contact():
    ds = cosim.run("funnel")
    energy = ds["funnel_energy"].values
    assert len(energy) > 5
    assert np.all(np.diff(energy) <= 0.0)
    assert abs(float(ds["final_distance"]) - float(ds["contact_distance"])) < 1e-4
    # every step stays inside its neighbourhood (radius 3 mm)
    steps = np.linalg.norm(np.diff(ds["funnel_position"].values, axis=0), axis=1)
    assert np.all(steps <= 3e-3 * (1 + 1e-12))


def test_funnel_with_fixed_orientation_also_descends():
    ds = cosim.run("funnel", overrides={"analysis.free_orientation": "fixed"})
    assert np.all(np.diff(ds["funnel_energy"].values) <= 0.0)


# ---------------------------------------------------------------- noncontact (§III-B)
@pytest.fixture(scope="module")
def noncontact_assembly():
    return builder.assemble(scene_mod.load("noncontact"))


def _lift_inputs(assembly):
    coil = assembly.parameter_sets["palm_coil"].values
    mag = assembly.parameter_sets["n52"].values
    plate = assembly.parameter_sets["plate"].values
    i = 10.25 / coil["R20"]  # T_amb = 20 degC: R = R20
    mg = plate["mass"] * 9.80665
    m1 = electromagnet_moment(
        i,
        coil["turns"],
        coil["area"],
        coil["core_remanence"],
        coil["core_volume"],
        coil["core_current_scale"],
    )
    m2 = permanent_magnet_moment(mag["remanence"], cylinder_volume(mag["diameter"], mag["height"]))
    return coil, mag, i, mg, m1, m2


def test_ucore_threshold_closed_form(noncontact_assembly):
    coil, _, i, mg, _, _ = _lift_inputs(noncontact_assembly)
    thresholds, weight, info = plate_part.lift_thresholds(noncontact_assembly)
    assert weight == pytest.approx(mg, rel=1e-12)
    expected = math.sqrt(MU0 * coil["turns"] ** 2 * i**2 * 1e-4 / (4 * mg))  # A_g = 1 cm^2
    assert thresholds["ucore"] + info["min_gap"] == pytest.approx(expected, rel=1e-6)


def test_dipole_threshold_closed_form(noncontact_assembly):
    coil, mag, _, mg, m1, m2 = _lift_inputs(noncontact_assembly)
    thresholds, _, _ = plate_part.lift_thresholds(noncontact_assembly)
    # coaxial dipoles: F = 3 mu0 m1 m2 / (2 pi d^4)
    d = (3 * MU0 * m1 * m2 / (2 * math.pi * mg)) ** 0.25
    assert thresholds["dipole"] == pytest.approx(d - coil["contact_radius"] - mag["contact_radius"], rel=1e-6)


def test_paper_claim_of_lift_from_6cm_does_not_hold():
    ds = cosim.run("noncontact", stop_time=0.1)
    assert not bool(ds["lift"])
    assert float(ds["gap"][0]) == pytest.approx(0.06, abs=1e-4)
    assert np.all(ds["lift_threshold_gap"].values < 0.02)  # both laws: a few mm to 2 cm, not 6 cm
    assert "does not hold" in ds.attrs["outcome"]
    # the simulated pull at 6 cm is the U-core law's 2 mN: two orders below the 0.245 N weight
    pull = float(ds["magnetic_force"].values[-1, 2])
    assert 1e-3 < pull < 3e-3


@pytest.mark.parametrize("law", ["ucore", "dipole"])
@pytest.mark.parametrize("factor,lifts", [(0.8, True), (1.25, False)])
def test_plate_lifts_below_threshold_and_stays_above(noncontact_assembly, law, factor, lifts):
    thresholds, _, _ = plate_part.lift_thresholds(noncontact_assembly)
    gap = factor * thresholds[law]
    ds = cosim.run(
        "noncontact",
        overrides={"parts.plate.gap": f"{gap} m", "parts.magnetics.law": law},
        stop_time=0.15,
    )
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    assert bool(ds["lift"]) is lifts
    if lifts:
        assert math.isfinite(float(ds["contact_time"]))
        # it stays at the coil: resting in contact (penalty penetration below 1 mm), not thrown off
        assert -1e-3 < float(ds["final_gap"]) <= 0.0
    else:
        assert float(np.max(ds["plate_height"].values)) < 1e-5


# ---------------------------------------------------------------- adduction / abduction (§IV)
def test_abduction_settles_at_the_calibrated_4_3_cm():
    ds = cosim.run("abduction")
    late = ds["tip_distance"].values[ds["time"].values > 1.3]
    assert abs(float(np.mean(late)) - 0.043) < 0.001
    assert float(np.ptp(late)) < 0.001
    assert not math.isfinite(float(ds["contact_time"]))
    # honest outcome: the symmetric repelling equilibrium is unstable
    assert float(ds["min_stiffness_eigenvalue"]) < 0
    assert "UNSTABLE" in ds.attrs["outcome"]


def test_calibration_reproduces_the_parameter_file():
    cal = calibrate.calibrate_lateral_stiffness(bracket=(0.35, 0.5))
    from cosim.config import params

    k_file = params.load("pneuflex_abduction", "finger").values["k_lat"]
    assert cal["tip_distance"] == pytest.approx(0.043, abs=1e-9)
    assert k_file == pytest.approx(cal["k_lat"], rel=1e-3)
    assert "calibrated to" in params.load("pneuflex_abduction", "finger").sources["k_lat"]


def test_adduction_closes_monotonically_until_contact():
    ds = cosim.run("adduction", stop_time=0.1)
    ct = float(ds["contact_time"])
    assert math.isfinite(ct) and ct < 0.05
    d = ds["tip_distance"].values[ds["time"].values < ct]
    assert d[0] == pytest.approx(0.028, abs=1e-9)
    assert np.all(np.diff(d) <= 0)  # the first step sees the coil still at 0 A: no force yet
    assert np.all(np.diff(d)[2:] < 0)
    # it rests in contact: centre distance = 2 x 10 mm contact radius, minus the penalty penetration
    assert 0.0195 < float(ds["final_tip_distance"]) < 0.0201


# ---------------------------------------------------------------- thin object (Fig. 6)
def test_thin_object_holding_force():
    ds = cosim.run("thin_object")
    f = ds["holding_force"].values
    assert np.all(np.diff(f) < 0)
    m = float(ds["coil_moment"])
    d = ds["thickness"].values + 2 * 0.010  # pole faces on the object: contact radius 10 mm each
    np.testing.assert_allclose(f, 3 * MU0 * m**2 / (2 * math.pi * d**4), rtol=1e-9)
    t_star = float(ds["max_thickness"])
    f_star = 3 * MU0 * m**2 / (2 * math.pi * (t_star + 0.02) ** 4)
    assert 2 * 0.5 * f_star == pytest.approx(0.020 * 9.80665, rel=1e-6)


# ---------------------------------------------------------------- pruning (docs/physics.md, "Thermal-state omission")
def test_omitting_the_thermal_state_when_the_bound_allows():
    # one CVODE system for both runs (monolithic): at rtol 1e-9, so that its error (about rtol
    # times the motion, and different for the two state vectors) is below the omission's effect
    tight = {"master.rtol": 1e-9}
    full = cosim.run("guidance", stop_time=0.02, overrides=tight)
    om = cosim.run(
        "guidance",
        stop_time=0.02,
        overrides={**tight, "parts.coil.thermal": False, "parts.coil.drift_tolerance": 2e-5},
    )
    assert json.loads(om.attrs["omitted_parts"]) == ["coil.thermal_state"]
    bound = json.loads(om.attrs["omission_bounds"])["coil.thermal_state"]
    assert bound["resistance_drift_bound"] < 2e-5
    # the bound holds: the full run's resistance drifted less than it
    r = full["coil__resistance"].values
    assert (r.max() - r[0]) / r[0] <= bound["resistance_drift_bound"]
    scale = np.abs(full["tip_position"].values - full["tip_position"].values[0]).max()
    assert np.abs(om["tip_position"].values - full["tip_position"].values).max() <= 1e-6 * scale
    assert "coil__T" not in om  # the isothermal FMU has no temperature state


def test_omission_is_refused_when_the_drift_is_not_negligible():
    with pytest.raises(InputError) as info:
        cosim.run("guidance", overrides={"parts.coil.thermal": False, "parts.coil.drift_tolerance": 1e-5})
    msg = str(info.value)
    assert "parts.coil.thermal" in msg and "cannot omit" in msg and "\n" not in msg


def test_auto_keeps_the_state_and_says_why():
    scene = scene_mod.load("guidance", {"parts.coil.thermal": "auto", "parts.coil.drift_tolerance": 1e-5})
    a = builder.assemble(scene)
    assert a.omitted_parts == []
    assert a.omission_bounds["coil.thermal_state"]["decision"].startswith("kept: resistance drift bound")


def test_scenes_carry_only_their_parts():
    a = builder.assemble(scene_mod.load("noncontact"))
    assert sorted(u.name for u in a.units) == ["magnetics", "n52", "palm_coil", "plate"]
    assert not any(f.startswith("finger") for f in (b.path.name for b in a.fmus.values()))
    g = builder.assemble(scene_mod.load("guidance"))
    assert sum(name.startswith("finger") for name in (b.path.name for b in g.fmus.values())) == 1


# ---------------------------------------------------------------- every scene from the CLI
@pytest.mark.parametrize("name", ["funnel", "noncontact", "adduction", "abduction", "thin_object"])
def test_every_scene_runs_from_the_cli(tmp_path, name):
    out = tmp_path / f"{name}.h5"
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", "run", name, "--out", str(out), "--stop-time", "0.05"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and out.with_suffix(".png").stat().st_size > 10_000
    assert "outcome" in proc.stdout
