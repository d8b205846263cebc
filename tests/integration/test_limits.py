"""The thermal-limit policy of a coil (docs/physics.md, "Thermal limits"): flag, stop or cut; always visible."""

from __future__ import annotations

import json

import numpy as np
import pytest

import cosim

pytestmark = pytest.mark.slow

# a tiny thermal capacity and a high voltage: the winding crosses class B (130 degC) in ~0.1 s
HOT = {"parts.coil.voltage": "40 V", "parts.coil.params.C_th": "0.05 J/K"}
T_LIMIT = 403.15  # class B [K]


def _run(policy: str):
    return cosim.run("guidance", overrides={**HOT, "parts.coil.limit_policy": policy}, stop_time=0.2)


def test_flag_records_the_violation_and_runs_on():
    ds = _run("flag")
    assert ds.attrs["status"] == "ok" and ds.attrs["limit_violated"] == 1
    assert float(ds["min_temperature_margin"]) < 0 and float(ds["peak_coil_temperature"]) > T_LIMIT + 10
    t_hit = json.loads(ds.attrs["events"])["limit_violated:coil.temperature_margin"]
    # the recorded time is the first sample with T > T_limit
    T = ds["coil_temperature"].values
    k = int(np.argmax(T > T_LIMIT))
    assert t_hit == pytest.approx(float(ds["time"][k]), abs=1e-12)
    assert float(ds["time"][-1]) == pytest.approx(0.2)


def test_stop_ends_the_run_at_the_violation():
    ds = _run("stop")
    assert ds.attrs["status"] == "stopped" and ds.attrs["limit_violated"] == 1
    assert float(ds["time"][-1]) < 0.2
    # stopped on the first step past the limit: less than one macro step of heating beyond it
    assert T_LIMIT < float(ds["coil_temperature"][-1]) < T_LIMIT + 2.0


def test_cut_switches_the_driver_off():
    ds = _run("cut")
    events = json.loads(ds.attrs["events"])
    t_cut = events["driver_cut:coil"]
    after = ds["time"].values > t_cut + 0.05  # 25 L/R time constants after the cut
    assert np.all(np.abs(ds["coil_current"].values[after]) < 1e-6)
    assert float(ds["peak_coil_temperature"]) < T_LIMIT + 2.0
