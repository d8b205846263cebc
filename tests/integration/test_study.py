"""Batch studies: the same results serially, on a process pool and on a Dask LocalCluster;
a study killed with SIGKILL resumes without losing or repeating a case; a non-physical case
fails alone; bad study files are one-line errors.  Short runs (0.09 s of the guidance scene)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr

import cosim
from cosim import cli
from cosim.assembly import results
from cosim.config import params
from cosim.study import runner
from cosim.study.runner import study
from cosim.study.store import summary

STOP = 0.09  # s: contact at 33-82 ms at 20 and 24 mm, none (yet) at 27.2 and 33 mm
STEP = 1e-3  # s: twice the scene's macro step, for speed (these tests check the study machinery)
GRID = f"""
[study]
name = "grid8"
scene = "guidance"
design = "grid"

[master]
stop_time = {{ value = {STOP}, unit = "s" }}
step = {{ value = {STEP * 1e3:g}, unit = "ms" }}

[parameters.current]
key = "parts.coil.voltage"
derive = "current_at_R20"
values = [0.05, 0.41]
unit = "A"

[parameters.offset]
key = "parts.target.offset"
direction = [25, 10, 4]
values = [20, 24, 27.2, 33]
unit = "mm"

[results]
metrics = ["contact_time", "final_gap", "peak_coil_temperature", "min_temperature_margin"]
timeseries = ["gap", "tip_position"]
interval = {{ value = 10, unit = "ms" }}

[success]
contact_time = {{ max = 50, unit = "ms" }}
"""
COMPARED = [
    "contact_time",
    "final_gap",
    "peak_coil_temperature",
    "min_temperature_margin",
    "gap",
    "tip_position",
]
pytestmark = pytest.mark.slow


def _same(a: xr.Dataset, b: xr.Dataset) -> None:
    """Identical (bit for bit, NaN where NaN) metrics and time series, every case ok."""
    for ds in (a, b):
        assert (ds["status"].values == "ok").all(), ds["message"].values
    for name in COMPARED:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("study") / "grid8.toml"
    path.write_text(GRID)
    return path


@pytest.fixture(scope="module")
def serial(grid_file: Path) -> xr.Dataset:
    return study(grid_file, out=grid_file.with_name("serial.h5"), workers=1, progress=False)


def test_serial_grid_matches_direct_runs_and_physics(serial: xr.Dataset, grid_file: Path) -> None:
    ds = serial
    assert ds["contact_time"].dims == ("current", "offset") and ds.attrs["n_ok"] == 8
    assert ds.attrs["complete"] == 1
    assert not grid_file.with_name("serial.h5.cases").exists()  # journal removed when complete
    # one case recomputed independently with cosim.run: the same numbers, bit for bit
    r20 = params.load("paper_coil", "coil").values["R20"]
    norm = math.sqrt(25.0**2 + 10.0**2 + 4.0**2)
    offset = [24.0 * (c / norm) for c in (25.0, 10.0, 4.0)]  # 24 mm along [25, 10, 4]
    direct = cosim.run(
        "guidance",
        overrides={"parts.coil.voltage": (0.05 * r20, "V"), "parts.target.offset": (offset, "mm")},
        stop_time=STOP,
        step=STEP,
    )
    case = ds.isel(current=0, offset=1)
    assert float(case["offset"]) == pytest.approx(0.024, rel=1e-15)
    assert float(case["contact_time"]) == float(direct["contact_time"])
    assert float(case["parts.coil.voltage"]) == pytest.approx(1.25, rel=1e-15)
    # time series decimated to 10 ms: the recorded samples at t = 0, 10, ..., 90 ms
    assert ds["time"].values == pytest.approx(np.arange(10) * 0.01, abs=1e-15)
    np.testing.assert_array_equal(case["gap"].values, direct["gap"].values[::10])
    # physics: contact comes later with a larger offset and earlier with a larger current
    t = ds["contact_time"].values
    assert np.isfinite(t[:, :2]).all() and np.isnan(t[:, 2:]).all()
    for row in t:
        finite = row[np.isfinite(row)]
        assert np.all(np.diff(finite) > 0)
    assert np.all(t[1, :2] < t[0, :2])
    # success: contact within 50 ms
    expected = np.where(np.isfinite(t) & (t <= 0.05), 1.0, 0.0)
    np.testing.assert_array_equal(ds["success"].values, expected)
    # the file on disk is the returned dataset, and h5py reads it
    on_disk = results.read(grid_file.with_name("serial.h5"))
    _same(ds, on_disk)
    with h5py.File(grid_file.with_name("serial.h5"), "r") as f:
        assert f["contact_time"].shape == (2, 4)
        assert f["contact_time"].attrs["units"] in (b"s", "s")
    for name in list(ds.data_vars) + list(ds.coords):
        assert "long_name" in ds[name].attrs, name
        if name != "xyz":
            assert "units" in ds[name].attrs, name


def test_process_pool_gives_identical_results(serial: xr.Dataset, grid_file: Path) -> None:
    pool = study(grid_file, out=grid_file.with_name("pool.h5"), workers=2, progress=False)
    assert pool.attrs["session_executor"] == "process pool" and pool.attrs["session_workers"] == 2
    _same(serial, pool)


def test_dask_local_cluster_gives_identical_results(serial: xr.Dataset, grid_file: Path) -> None:
    ds = study(grid_file, out=grid_file.with_name("dask.h5"), workers=2, scheduler="local", progress=False)
    assert ds.attrs["session_executor"] == "dask"
    _same(serial, ds)


def _preloaded() -> bool:
    return "cosim.study.worker" in sys.modules and "cosim.api" in sys.modules


def test_studies_on_one_running_cluster_start_warm_and_agree(serial: xr.Dataset, grid_file: Path) -> None:
    """Two studies on one LocalCluster (``scheduler=Client``): its workers come from the forkserver
    with cosim already imported (before any case), and both give the serial results."""
    distributed = pytest.importorskip("distributed")
    with runner.local_cluster(2) as cluster, distributed.Client(cluster) as client:
        warm = client.run(_preloaded)
        assert len(warm) == 2 and all(warm.values()), warm
        for name in ("cluster-a.h5", "cluster-b.h5"):
            ds = study(grid_file, out=grid_file.with_name(name), scheduler=client, progress=False)
            assert ds.attrs["session_executor"] == "dask" and ds.attrs["session_workers"] == 2
            _same(serial, ds)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def test_sigkill_midway_then_resume(serial: xr.Dataset, grid_file: Path) -> None:
    out = grid_file.with_name("killed.h5")
    journal = grid_file.with_name("killed.h5.cases")
    cmd = [sys.executable, "-m", "cosim", "study", str(grid_file), "--out", str(out), "--workers", "2"]
    log = grid_file.with_name("killed.log")
    with log.open("wb") as stderr:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    deadline = time.monotonic() + 120
    while len(list(journal.glob("case-*.json"))) < 2:
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)  # the study process only; its workers notice and exit
    proc.wait()
    deadline = time.monotonic() + 20
    while _group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    orphans = _group_alive(proc.pid)
    if orphans:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not orphans, "pool workers outlived the killed study process"
    # the study file is readable after the kill: a complete earlier snapshot
    partial = results.read(out)
    assert partial.attrs["complete"] == 0 and partial.attrs["n_pending"] > 0
    before = {p.name: p.read_bytes() for p in journal.glob("case-*.json")}
    assert 2 <= len(before) < 8
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(before)} done before" in rerun.stdout
    ds = results.read(out)
    assert ds.attrs["complete"] == 1 and ds.attrs["n_ok"] == 8
    assert sorted(ds["case_index"].values.reshape(-1)) == list(range(8))  # every case once
    session = ds["session"].values.reshape(-1)
    done_first = {int(name[5:11]) for name in before}
    assert {i for i in range(8) if session[i] == 1} == done_first  # kept, not recomputed
    assert int(ds.attrs["session_cases"]) == 8 - len(before)
    _same(serial, ds)


def test_non_physical_case_fails_alone(tmp_path: Path) -> None:
    text = f"""
[study]
name = "pressures"
scene = "guidance"
design = "cases"
[master]
stop_time = {{ value = {STOP}, unit = "s" }}
step = {{ value = {STEP * 1e3:g}, unit = "ms" }}
[parameters.pressure]
key = "parts.finger.pressure"
values = [10, -2, 10]
unit = "kPa"
[parameters.voltage]
key = "parts.coil.voltage"
values = [10.25, 10.25, 5]
unit = "V"
[results]
metrics = ["contact_time", "final_gap"]
"""
    path = tmp_path / "pressures.toml"
    path.write_text(text)
    ds = study(path, out=tmp_path / "p.h5", workers=1, progress=False)
    assert list(ds["status"].values) == ["ok", "failed", "ok"]
    message = str(ds["message"].values[1])
    assert "parts.finger.pressure" in message and "non-physical" in message
    assert math.isnan(float(ds["contact_time"][1]))
    base = cosim.run("guidance", stop_time=STOP, step=STEP)
    assert float(ds["final_gap"][0]) == float(base["final_gap"])  # case 0 is the base scene
    assert float(ds["final_gap"][0]) != float(ds["final_gap"][2])
    assert float(ds["pressure"][1]) == -2000.0 and ds["pressure"].attrs["units"] == "Pa"
    text = summary(ds)
    assert "3 cases: 2 ok, 1 failed" in text
    assert "failed: case 1 (pressure=-2000 Pa, voltage=10.25 V): " in text


def test_swept_step_stop_time_and_algorithm_reach_their_cases(tmp_path: Path) -> None:
    # a swept macro step, stop time or algorithm reaches its case (each case equals the direct run
    # with its settings), it is not replaced by the scene's own setting
    text = """
[study]
name = "settings"
scene = "guidance"
design = "cases"
[parameters.step]
key = "master.step"
values = [1, 2, 1]
unit = "ms"
[parameters.stop]
key = "scene.stop_time"
values = [20, 20, 40]
unit = "ms"
[parameters.algorithm]
key = "master.algorithm"
values = ["jacobi", "gauss-seidel", "gauss-seidel"]
[results]
metrics = ["final_gap"]
"""
    path = tmp_path / "settings.toml"
    path.write_text(text)
    ds = study(path, out=tmp_path / "s.h5", workers=1, progress=False)
    assert list(ds["status"].values) == ["ok"] * 3
    for i, (h, stop, alg) in enumerate(
        ((1e-3, 0.02, "jacobi"), (2e-3, 0.02, "gauss-seidel"), (1e-3, 0.04, "gauss-seidel"))
    ):
        direct = cosim.run("guidance", algorithm=alg, step=h, stop_time=stop)
        assert float(ds["final_gap"][i]) == float(direct["final_gap"]), i
    gaps = ds["final_gap"].values
    assert len(set(gaps.tolist())) == 3  # three different runs (the tip moves ~0.1 mm in 20 ms)


BAD = [
    (
        "unknown key",
        GRID.replace('design = "grid"', 'design = "grid"\ncolor = "red"'),
        "study.color: unknown key",
    ),
    (
        "not a scene key",
        GRID.replace('key = "parts.target.offset"', 'key = "parts.target.ofset"'),
        "parameters.offset.key: 'parts.target.ofset' does not fit scene 'guidance'",
    ),
    ("empty range", GRID.replace("values = [0.05, 0.41]", "start = 0.1\nstop = 0.5\nnum = 0"), "empty range"),
    (
        "unknown metric",
        GRID.replace('"final_gap",', '"lift",'),
        "results.metrics: 'lift' is not a scalar metric of scene 'guidance'",
    ),
]


@pytest.mark.parametrize(("what", "text", "expected"), BAD, ids=[b[0] for b in BAD])
def test_bad_study_file_cli(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], what: str, text: str, expected: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert cli.main(["study", str(path), "--out", str(tmp_path / "bad.h5")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cosim: error: {path}: "), err
    assert expected in err, err
    assert not (tmp_path / "bad.h5").exists()


def test_bad_study_file_subprocess_no_traceback(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(BAD[1][1])
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", "study", str(path)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1
