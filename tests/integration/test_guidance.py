"""The guidance scene end to end: contact, step convergence, dataset contract."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest
import xarray as xr

import cosim
from cosim.assembly import results

pytestmark = pytest.mark.slow


def test_reaches_contact(guidance_ds):
    ds = guidance_ds
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    ct = float(ds["contact_time"])
    assert math.isfinite(ct) and 0.0 < ct < 0.2
    # before contact the gap closes monotonically from its initial value
    gap = ds["gap"].values
    before = ds["time"].values < ct
    assert gap[0] > 0.014  # |[25, 10, 4] mm| - 12.5 mm contact distance = 14.7 mm
    assert np.all(np.diff(gap[before]) < 1e-12)
    # at the end it rests in contact: penetration = normal force / contact stiffness (< 1 mm)
    assert -1e-3 < float(ds["final_gap"]) <= 0.0


def test_halving_the_macro_step_moves_contact_time_by_less_than_one_percent(guidance_ds):
    h = guidance_ds.attrs["macro_step"]
    fine = cosim.run("guidance", step=h / 2, stop_time=0.15)
    a, b = float(guidance_ds["contact_time"]), float(fine["contact_time"])
    assert abs(a - b) / b < 0.01


def test_jacobi_agrees_with_gauss_seidel_on_contact_time(guidance_ds):
    jac = cosim.run("guidance", algorithm="jacobi", stop_time=0.15)
    assert jac.attrs["algorithm"] == "jacobi"
    a, b = float(guidance_ds["contact_time"]), float(jac["contact_time"])
    assert abs(a - b) / b < 0.01


def test_dataset_contract(guidance_ds):
    ds = guidance_ds
    for name, dims, unit in [
        ("tip_position", ("time", "xyz"), "m"),
        ("gap", ("time",), "m"),
        ("coil_current", ("time",), "A"),
        ("coil_temperature", ("time",), "K"),
        ("magnetic_force", ("time", "xyz"), "N"),
        ("contact_time", (), "s"),
        ("final_gap", (), "m"),
    ]:
        assert ds[name].dims == dims
        assert ds[name].attrs["units"] == unit
        assert ds[name].attrs["long_name"]
    for var in ds.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs
    for key in ("scene_text", "algorithm", "macro_step", "wall_time", "versions", "fmu_sha256"):
        assert key in ds.attrs
    assert "[parts.finger]" in ds.attrs["scene_text"]
    t = ds["time"].values
    k = np.arange(len(t))
    np.testing.assert_array_equal(t, 0.0 + k * ds.attrs["macro_step"])  # t0 + k*h, not accumulated
    # the coil current settles at V / R(T): 10.25 V / 25 Ohm at about 20 degC
    assert abs(float(ds["coil_current"][-1]) - 0.41) < 0.41 * 2e-3


def test_dataset_round_trip(guidance_ds, tmp_path):
    path = results.write(guidance_ds, tmp_path / "g.h5")
    back = results.read(path)
    xr.testing.assert_identical(back, guidance_ds)
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(f["tip_position"][...], guidance_ds["tip_position"].values)
        np.testing.assert_array_equal(f["time"][...], guidance_ds["time"].values)
        assert f["gap"].attrs["units"] in (b"m", "m")
        assert f.attrs["scene_name"] in (b"guidance", "guidance")


def test_divergence_is_diagnosed_and_partial_result_kept():
    # a contact far too stiff for an explicit coupling at this macro step
    ds = cosim.run(
        "guidance",
        overrides={
            "parts.magnetics.contact_stiffness": "1e9 N/m",
            "parts.magnetics.contact_damping": "0 N.s/m",
        },
        algorithm="jacobi",
        step=2e-3,
        stop_time=0.3,
        accept_inaccurate=True,  # past the load-time refusal (omega h = 280): the run's own diagnosis
    )
    assert ds.attrs["status"] == "failed"
    msg = ds.attrs["message"]
    assert "unit '" in msg and "variable '" in msg and "t = " in msg
    assert len(ds["time"]) > 10  # the samples before the failure are kept
