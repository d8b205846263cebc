"""Guidance with a soft landing: the optimal voltage schedule lands the fingertip at the arrival
time with a bounded approach speed, uses less Joule energy than the constant currents that reach
the target, and the FMU co-simulation of the schedule agrees with the optimiser's prediction."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cosim

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def landing():
    ds = cosim.api.schedule("guidance_soft_landing")
    run = cosim.run("guidance_soft_landing", schedule=ds)
    return ds, run, json.loads(ds.attrs["settings"])


def test_prediction_meets_every_constraint(landing):
    ds, _, s = landing
    assert abs(float(ds["arrival_gap"])) <= 0.25 * s["gap_tolerance"]  # gap 0 at the arrival time
    assert float(ds["arrival_approach_speed"]) <= s["approach_speed_max"]
    assert float(ds["min_holding_force"]) >= s["holding_force"]
    t = ds["time"].values
    assert np.all(ds["gap"].values[t < s["horizon"] - 1e-3] > 0)  # no contact before the arrival
    # so the landing (first contact) is the arrival, at a speed within the bound
    assert float(ds["landing_time"]) == pytest.approx(s["horizon"], abs=1e-3)
    assert float(ds["landing_speed"]) <= s["approach_speed_max"]
    assert np.max(np.abs(ds["coil_voltage"].values)) <= s["voltage_max"]
    assert np.max(np.abs(ds["coil_current"].values)) <= s["current_max"]
    assert float(ds["peak_coil_temperature"]) <= s["temperature_max"] - s["temperature_margin"]
    # the NLP's own trajectory (collocation) and the simulated prediction agree at the nodes
    assert float(ds["collocation_gap_error"]) < 0.2 * s["gap_tolerance"]  # 20 µm


def test_the_bundled_example_solves_to_a_certified_optimum(landing):
    """IPOPT (exact Hessian) reports the KKT conditions met to its tolerance in every solve,
    refinements included, so `cosim schedule guidance_soft_landing` exits 0 without a flag."""
    ds, _, _ = landing
    assert ds.attrs["solver_status"] == "Solve_Succeeded"
    assert int(ds.attrs["solver_certified"]) == 1
    assert all(status == "Solve_Succeeded" for status, _, _ in json.loads(ds.attrs["solves"]))
    assert "exact Hessian" in ds.attrs["solver"]


def test_energy_is_below_the_constant_current_baselines(landing):
    """'same_arrival' is the constant current (ideal driver) that reaches the target exactly at the
    arrival time -- the same motion -- and lands at several times the speed bound; 'paper' is 0.41 A."""
    ds, _, s = landing
    e = float(ds["optimal_energy"])
    same = ds.sel(baseline="same_arrival")
    paper = ds.sel(baseline="paper")
    assert float(same["baseline_contact_time"]) == pytest.approx(s["horizon"], abs=1e-3)
    assert e < 0.95 * float(same["baseline_energy"])
    assert e < 0.01 * float(paper["baseline_energy"])
    assert float(same["baseline_approach_speed"]) > 3 * s["approach_speed_max"]
    assert float(paper["baseline_approach_speed"]) > 10 * s["approach_speed_max"]


def test_co_simulation_replay_agrees_and_meets_every_constraint(landing):
    ds, run, s = landing
    rep = json.loads(run.attrs["schedule_verification"])
    assert rep["ok"], rep
    assert rep["discrepancy"]["gap"] <= s["gap_tolerance"]  # 0.1 mm (scene)
    assert rep["discrepancy"]["temperature"] <= s["temperature_tolerance"]  # 0.01 K (scene)
    c = rep["constraints"]
    assert c["arrival"]["value"] <= s["horizon"] + s["time_tolerance"]
    assert c["approach_speed_max"]["value"] <= s["approach_speed_max"]
    assert c["holding_force"]["value"] >= s["holding_force"]
    assert abs(float(run["final_gap"])) <= s["gap_tolerance"]  # still held at the end
    # the replay applied the schedule: the recorded voltage is the interval voltage
    t = run["time"].values
    k = np.searchsorted(ds["node_time"].values, t + 1e-9, side="right") - 1
    V = ds["interval_voltage"].values[np.clip(k, 0, ds.sizes["interval"] - 1)]
    assert np.array_equal(run["schedule__voltage"].values, V)
