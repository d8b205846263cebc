"""The numbers README.md publishes for the bundled scenes, pinned to their printed precision.

Each test compares a dataset value with the figure as the README prints it
("Result with the default parameters" and the table "The paper's scenes"),
with a tolerance of half a unit of the last printed digit: ``printed("104.6")``
accepts [104.55, 104.65].  So a change that moves a published number fails
here, and the README has to be updated with it.  Every scene is run once, with
its default parameters and stop time, by a module-scoped fixture.
"""

from __future__ import annotations

import numpy as np
import pytest

import cosim

pytestmark = pytest.mark.slow

MM, CM, MS, MN = 1e3, 1e2, 1e3, 1e3  # SI -> the README's units


def printed(text: str) -> object:
    """``pytest.approx`` of a number as printed: +- half a unit of its last digit."""
    decimals = len(text.partition(".")[2])
    return pytest.approx(float(text), abs=0.5 * 10.0**-decimals)


@pytest.fixture(scope="module")
def guidance():
    ds = cosim.run("guidance")  # the README's run: 0.6 s, monolithic ("auto"), 0.5 ms output grid
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    return ds


@pytest.fixture(scope="module")
def adduction():
    ds = cosim.run("adduction")
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    return ds


@pytest.fixture(scope="module")
def abduction():
    ds = cosim.run("abduction")  # about 20 s
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    return ds


@pytest.fixture(scope="module")
def noncontact():
    ds = cosim.run("noncontact")
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    return ds


def test_printed_tolerance_is_half_a_unit_of_the_last_digit():
    assert 104.649 == printed("104.6") and 104.551 == printed("104.6")
    assert 104.66 != printed("104.6") and 0.1249 == printed("0.12") and 0.126 != printed("0.12")
    assert 13.4 == printed("13") and 13.6 != printed("13")


# ---------------------------------------------------------------- guidance
def test_guidance_headline(guidance):
    ds = guidance
    assert ds.attrs["algorithm"] == "monolithic" and ds.attrs["algorithm_requested"] == "auto"
    assert ds.attrs["macro_step"] == 0.5e-3
    assert float(ds["time"][-1]) == pytest.approx(0.6, abs=1e-12)
    # monolithic: the reference's 104.29 ms (Gauss-Seidel with hold at 0.5 ms: 104.63 ms, +0.34 ms)
    assert float(ds["contact_time"]) * MS == printed("104.3")
    # penalty penetration at rest: final gap is minus the penetration
    assert -float(ds["final_gap"]) * MM == printed("0.36")
    # the coil warms by 0.12 K in 0.6 s
    temperature = ds["coil_temperature"].values
    assert (temperature[-1] - temperature[0]) == printed("0.12")


def test_guidance_contact_time_does_not_depend_on_the_stop_time(guidance, guidance_ds):
    # the session fixture stops at 0.2 s: same trajectory up to then, so the same contact instant
    assert float(guidance_ds["contact_time"]) == pytest.approx(float(guidance["contact_time"]), abs=1e-12)


# ---------------------------------------------------------------- adduction / abduction
def test_adduction_headline(adduction):
    ds = adduction
    assert ds.attrs["algorithm"] == "monolithic"
    # one CVODE system (Jacobi at 0.5 ms: 19.22 ms, +0.38 ms of coupling error)
    assert float(ds["contact_time"]) * MS == printed("18.8")
    assert float(ds["initial_tip_distance"]) * CM == printed("2.80")
    assert float(ds["final_tip_distance"]) * CM == printed("1.98")


def test_abduction_ends_at_4_29_cm(abduction):
    # the tip distance at the end of the 1.5 s run (what `cosim run abduction` prints): still swinging
    assert float(abduction["final_tip_distance"]) * CM == printed("4.29")


def test_abduction_oscillates_about_the_calibrated_4_30_cm(abduction):
    ds = abduction
    # the static equilibrium the lateral stiffness was calibrated to
    assert float(ds["static_tip_distance"]) * CM == printed("4.30")
    # the late motion is a decaying oscillation (period about 0.19 s) about it: its mean over the last 0.2 s
    late = ds["tip_distance"].values[ds["time"].values >= float(ds["time"][-1]) - 0.2]
    assert float(np.mean(late)) * CM == printed("4.30")


# ---------------------------------------------------------------- noncontact
def test_noncontact_headline(noncontact):
    ds = noncontact
    assert not bool(ds["lift"])
    assert float(ds["gap"][0]) * CM == printed("6")
    assert float(ds["plate_weight"]) * MN == printed("245")
    threshold = dict(zip(ds["law"].values, ds["lift_threshold_gap"].values * MM, strict=True))
    assert threshold["ucore"] == printed("5.07")
    assert threshold["dipole"] == printed("17.8")


def test_noncontact_pull_at_6_cm(noncontact):
    ds = noncontact
    gap0 = 0.06  # [m] the scene's initial gap (the recorded gap[0] is 60.02 mm)
    # the tabulated pull curves (geometric grid, 120 points), interpolated log-log at 6 cm
    log_grid = np.log(ds["gap_grid"].values)
    pull = {
        str(law): np.exp(np.interp(np.log(gap0), log_grid, np.log(ds["pull_force"].sel(law=law).values)))
        for law in ds["law"].values
    }
    assert pull["ucore"] * MN == printed("2.1")
    assert pull["dipole"] * MN == printed("7.5")
    # the co-simulation (U-core law) pulls the plate with the same 2.1 mN at the end of the run
    assert float(ds["magnetic_force"].values[-1, 2]) * MN == printed("2.1")


# ---------------------------------------------------------------- funnel (analysis)
def test_funnel_headline():
    ds = cosim.run("funnel")
    assert ds.sizes["step"] - 1 == 13  # positions 0..13: 13 funnel steps
    assert float(ds["contact_distance"]) * MM == printed("5.000")
    assert float(ds["final_distance"]) * MM == printed("5.000")


# ---------------------------------------------------------------- thin object (analysis)
def test_thin_object_headline():
    ds = cosim.run("thin_object")
    force = ds["holding_force"]
    assert float(force.sel(thickness=0.0)) == printed("4.54")
    at_30 = force.sel(thickness=0.030, method="nearest")
    assert float(at_30["thickness"]) == pytest.approx(0.030, abs=1e-12)
    assert float(at_30) == printed("0.12")
    assert float(ds["max_thickness"]) * MM == printed("23.9")
