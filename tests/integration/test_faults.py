"""Fault tests (docs/reliability.md, "Files, caches and outputs"): a full disk and a read-only
directory (small tmpfs mounts; skipped where mounting is not permitted), corrupt and substituted
cache entries, two writers on one output or study store, scene names that try to be paths, and
pool workers that outlive their parent."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
import xarray as xr

from cosim import api, cli
from cosim.assembly import build, results
from cosim.config import params
from cosim.core import files
from cosim.errors import CacheError
from cosim.parts import coil as coil_part
from cosim.schedule import model as schedule_model
from cosim.study import runner

SHORT = ["--stop-time", "0.01"]  # s: 20 macro steps of the guidance scene; these tests check files
REPO = Path(__file__).resolve().parents[2]
STUDY = """
[study]
name = "faults"
scene = "guidance"
design = "grid"

[master]
stop_time = { value = 0.004, unit = "s" }

[parameters.voltage]
key = "parts.coil.voltage"
values = [4, 8, 12]
unit = "V"

[results]
metrics = ["final_gap"]
"""


def _mount(point: Path, options: str) -> Iterator[Path]:
    point.mkdir()
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True, text=True
    )
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({proc.stderr.strip() or 'mount failed'})")
    try:
        yield point
    finally:
        subprocess.run(["umount", str(point)], check=False)


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 48 kB tmpfs: too small for the dataset of a short guidance run (about 70 kB)."""
    yield from _mount(tmp_path / "full", "size=48k")


@pytest.fixture
def read_only(tmp_path: Path) -> Iterator[Path]:
    """A read-only tmpfs (root ignores file modes, so chmod would not do)."""
    yield from _mount(tmp_path / "ro", "ro,size=64k")


def _one_line_error(capsys: pytest.CaptureFixture[str], *words: str) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("cosim: error: "), err
    assert "Traceback" not in err and all(w in lines[0] for w in words), err
    return lines[0]


def _cosim(*args: str, cwd: Path | None = None) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "cosim", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


# ---------------------------------------------------------------------------------------------- outputs


def test_full_disk_run_is_one_line_exit_3_and_no_crash(full_disk: Path) -> None:
    """Before: SIGSEGV (exit 139) when h5py re-closed the HDF5 file whose close failed with ENOSPC,
    and a .tmp left behind.  A subprocess, so that a crash could not take pytest with it."""
    proc = _cosim("run", "guidance", *SHORT, "--out", str(full_disk / "g.h5"))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err
    assert (
        err.strip()
        == f"cosim: error: {full_disk / 'g.h5'}: cannot write the dataset: no space left on device"
    )
    assert list(full_disk.iterdir()) == []  # no torn file, no temporary


def test_full_disk_study_is_one_line_exit_3(
    full_disk: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    study = tmp_path / "faults.toml"
    study.write_text(STUDY)
    code = cli.main(["study", str(study), "--out", str(full_disk / "s.h5"), "--workers", "1"])
    assert code == 3
    _one_line_error(capsys, "no space left on device")
    leftovers = [p for p in full_disk.rglob("*") if p.is_file()]
    assert not [p for p in leftovers if ".tmp" in p.name], leftovers


def _not_called(*args: object, **kwargs: object) -> None:
    raise AssertionError("the output path must be checked before anything is computed")


def test_read_only_directory_is_refused_before_the_run(
    read_only: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(api, "run", _not_called)
    assert cli.main(["run", "guidance", *SHORT, "--out", str(read_only / "g.h5")]) == 3
    _one_line_error(capsys, "read-only file system")


def test_device_output_is_refused_and_left_alone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`--out /dev/null` as root turned /dev/null into a regular file.  Tested on a device node of
    the same kind made in tmp_path (never the real /dev/null), or a FIFO where mknod is denied."""
    dev = tmp_path / "null"
    try:
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
        word = "character device"
    except OSError:
        os.mkfifo(dev)
        word = "FIFO"
    before = os.stat(dev)
    assert cli.main(["run", "guidance", *SHORT, "--out", str(dev)]) == 3
    _one_line_error(capsys, word)
    after = os.stat(dev)
    assert (after.st_mode, after.st_ino) == (before.st_mode, before.st_ino)


def test_scene_name_never_becomes_a_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    work = tmp_path / "a" / "b" / "c"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    code = cli.main(["run", "guidance", *SHORT, "--set", "scene.name=../../../x"])
    if code == 2:  # the loader refuses the name itself: fine, nothing was written
        _one_line_error(capsys, "name")
    else:
        assert code == 0
        assert (work / "out" / "x.h5").is_file()
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert all(w.startswith("a/b/c/out/") for w in written), written


WRITER = """
import sys
import numpy as np, xarray as xr
from cosim.assembly import results

ds = xr.Dataset({"x": ("time", np.full(5000, float(sys.argv[2])))}, attrs={"writer": sys.argv[2]})
print("ready", flush=True)
sys.stdin.readline()
for _ in range(int(sys.argv[3])):
    results.write(ds, sys.argv[1])
print("done", flush=True)
"""


def test_two_writers_on_one_out_both_succeed(tmp_path: Path) -> None:
    """Before: one fixed ``X.h5.tmp`` name for every process, so the second writer's HDF5 open
    failed with BlockingIOError.  Here another process and this one write the same path 20 times
    each, at the same time: every write succeeds and the file is always one writer's whole file."""
    out, script, n = tmp_path / "same.h5", tmp_path / "writer.py", 20
    script.write_text(WRITER)
    other = subprocess.Popen(
        [sys.executable, str(script), str(out), "2", str(n)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert other.stdout is not None and other.stdin is not None
    assert other.stdout.readline().strip() == "ready"
    mine = xr.Dataset({"x": ("time", np.full(5000, 1.0))}, attrs={"writer": "1"})
    other.stdin.write("go\n")
    other.stdin.flush()
    seen = set()
    for _ in range(n):
        results.write(mine, out)
        ds = results.read(out)
        value = ds.attrs["writer"]
        np.testing.assert_array_equal(ds["x"].values, np.full(5000, float(value)))  # never mixed
        seen.add(value)
    rest, err = other.communicate(timeout=60)
    assert other.returncode == 0 and rest.strip() == "done", err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["same.h5", "writer.py"]  # no temporaries
    assert seen <= {"1", "2"}


HOLDER_LOCK = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT)
fcntl.flock(fd, fcntl.LOCK_EX)
os.write(fd, f"{os.getpid()}\\n".encode())
print("locked", flush=True)
sys.stdin.readline()
"""


def test_second_study_on_one_store_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: two studies on one --out both reported success and one study's results were lost.
    The first writer is another process holding the store's lock the way a running study does
    (flock on ``.NAME.lock`` with its pid); the second study is refused before it runs anything,
    and runs once the first is gone."""
    study = tmp_path / "faults.toml"
    study.write_text(STUDY)
    out = tmp_path / "s.h5"
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER_LOCK, str(files.lock_path(out))],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout is not None and holder.stdin is not None
    try:
        assert holder.stdout.readline().strip() == "locked"
        with monkeypatch.context() as m:
            m.setattr(runner, "_preflight", _not_called)  # refused before its own pre-flight run
            assert cli.main(["study", str(study), "--out", str(out), "--workers", "1"]) == 3
        _one_line_error(capsys, "being written by another cosim process", f"pid {holder.pid}")
        assert not out.exists()
    finally:
        holder.communicate(input="\n", timeout=30)
    assert cli.main(["study", str(study), "--out", str(out), "--workers", "1"]) == 0
    ds = results.read(out)
    assert ds.attrs["study_name"] == "faults" and int(ds.attrs["n_ok"]) == 3
    assert not files.lock_path(out).exists()


# ---------------------------------------------------------------------------------------------- caches


@pytest.fixture
def coil_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """A private FMU cache holding the two coil FMUs (copied from the session's cache)."""
    pset = params.load("paper_coil", "coil")
    thermal, iso = coil_part.fmu_block(pset, True), coil_part.fmu_block(pset, False)
    source = {name: build.build(b).path for name, b in (("thermal", thermal), ("iso", iso))}
    cache = tmp_path / "fmus"
    cache.mkdir()
    for path in source.values():
        shutil.copy(path, cache / path.name)
        shutil.copy(build.record_path(path), cache / build.record_path(path).name)
    monkeypatch.setenv("COSIM_FMU_DIR", str(cache))
    return {"thermal": thermal, "iso": iso, "cache": cache, "source": source}


def _state_names(fmu: Path) -> set[str]:
    """The continuous states of an FMU, from its modelDescription.xml."""
    md = fmpy.read_model_description(str(fmu))
    return {v.derivative.name for v in md.modelVariables if v.derivative is not None}


@pytest.mark.parametrize("damage", ["truncated", "bit-flipped"])
def test_damaged_fmu_is_rebuilt_not_used(coil_cache: dict[str, object], damage: str) -> None:
    block = coil_cache["thermal"]
    path = build.cached(block)  # type: ignore[arg-type]
    data = bytearray(path.read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    else:
        data[len(data) // 3] ^= 0x10
    path.write_bytes(bytes(data))
    assert "differs from the recorded" in build.cache_problem(path)
    built = build.build(block)  # type: ignore[arg-type]
    assert built.path == path and built.note.startswith("rebuilt: SHA-256")
    assert build.cache_problem(path) == "" and zipfile.is_zipfile(path)
    assert build.validate(path) == []


def test_substituted_fmu_is_rebuilt_and_reported(
    coil_cache: dict[str, object], capsys: pytest.CaptureFixture[str]
) -> None:
    """The isothermal coil copied over the thermal one's name (file, and record too): it must not run
    as the thermal coil.  `fmus validate` and `fmus list` report it; the next build replaces it."""
    thermal = build.cached(coil_cache["thermal"])  # type: ignore[arg-type]
    iso = build.cached(coil_cache["iso"])  # type: ignore[arg-type]
    heat_states = _state_names(thermal) - _state_names(iso)
    assert heat_states  # the thermal coil has a temperature state the isothermal one lacks
    shutil.copy(iso, thermal)
    assert "differs from the recorded" in build.cache_problem(thermal)
    assert cli.main(["fmus", "validate", str(thermal)]) == 1
    assert "fails its cache check" in capsys.readouterr().out
    assert cli.main(["fmus", "list"]) == 1
    assert "FAILS CHECK" in capsys.readouterr().out
    shutil.copy(build.record_path(iso), build.record_path(thermal))  # the record substituted as well
    assert "another model" in build.cache_problem(thermal)
    built = build.build(coil_cache["thermal"])  # type: ignore[arg-type]
    assert built.note and heat_states <= _state_names(built.path)
    assert json.loads(build.record_path(thermal).read_text())["name"] == "coil"


def test_damaged_fmu_without_a_compiler_is_one_line(
    coil_cache: dict[str, object], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = build.cached(coil_cache["thermal"])  # type: ignore[arg-type]
    path.write_bytes(path.read_bytes()[:1000])
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(CacheError) as info:
        build.build(coil_cache["thermal"])  # type: ignore[arg-type]
    msg = str(info.value)
    assert "\n" not in msg and "cannot be rebuilt" in msg and "gcc" in msg


def _tiny_function() -> ca.Function:
    x = ca.MX.sym("x", 2)
    return ca.Function("h15b_tiny", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))])


def test_schedule_library_is_verified_before_loading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path))
    f = schedule_model.compile_model("h15b_tiny", _tiny_function())
    expected = np.array([[0.6], [np.sin(0.3)]])
    np.testing.assert_allclose(np.asarray(f([0.3, 2.0])), expected, rtol=1e-12)
    (lib,) = (tmp_path / "schedule").glob("*.so")
    # truncated on disk; a new inode, as this process has the library mapped (an in-place write
    # would be a SIGBUS here: exactly what loading an unchecked damaged library risks)
    damaged = tmp_path / "damaged.so"
    damaged.write_bytes(lib.read_bytes()[:200])
    damaged.replace(lib)
    assert "differs from the recorded" in schedule_model._library_problem(lib)
    f = schedule_model.compile_model("h15b_tiny", _tiny_function())
    assert schedule_model._library_problem(lib) == ""
    np.testing.assert_allclose(np.asarray(f([0.3, 2.0])), expected, rtol=1e-12)
    assert sorted(p.name for p in (tmp_path / "schedule").iterdir()) == [lib.name, lib.name + ".sha256"]


COMPILER = """
import sys
import casadi as ca
from cosim.schedule import model

x = ca.MX.sym("x", 2)
f = ca.Function("h15b_tiny", [x], [ca.vertcat(x[0] * x[1], ca.sin(x[0]))])
print("ready", flush=True)
sys.stdin.readline()
print(float(model.compile_model("h15b_tiny", f)([0.3, 2.0])[0]), flush=True)
"""


def test_two_processes_compile_one_library_on_an_empty_cache(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Before: both wrote the same fixed ``NAME-HASH.c`` and raced.  Another process and this
    one compile the same model into an empty cache at the same moment: both succeed."""
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path))
    other = subprocess.Popen(
        [sys.executable, "-c", COMPILER],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert other.stdout is not None and other.stdin is not None
    assert other.stdout.readline().strip() == "ready"
    other.stdin.write("go\n")
    other.stdin.flush()
    f = schedule_model.compile_model("h15b_tiny", _tiny_function())
    assert float(f([0.3, 2.0])[0]) == pytest.approx(0.6, rel=1e-12)
    out, err = other.communicate(timeout=120)
    assert other.returncode == 0, err
    assert float(out) == pytest.approx(0.6, rel=1e-12)
    (lib,) = (tmp_path / "schedule").glob("*.so")
    assert schedule_model._library_problem(lib) == ""
    assert sorted(p.name for p in (tmp_path / "schedule").iterdir()) == [lib.name, lib.name + ".sha256"]


# ---------------------------------------------------------------------------------------------- workers

HOLDER = """
import multiprocessing, os, sys, time
from concurrent.futures import ProcessPoolExecutor
from cosim.study import runner


def hold(folder):
    open(os.path.join(folder, str(os.getpid())), "w").close()
    sum(range(10**13))  # a long C call holding the GIL: a polling thread cannot run meanwhile


if __name__ == "__main__":
    ex = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                             initializer=runner._worker_init, initargs=(os.getpid(),))
    ex.submit(hold, sys.argv[1])
    time.sleep(600)
"""


def _gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return True
    return state in ("Z", "X")  # a zombie has exited; only its entry waits to be reaped


def _worker_lifetime_after_kill(tmp_path: Path, holder: str) -> float:
    """Run ``holder`` (it writes its worker's pid into the folder it is given, with the worker busy),
    SIGKILL it and return how long [s] the worker outlives it (5 s at most)."""
    script, folder = tmp_path / "holder.py", tmp_path / "pids"
    script.write_text(holder)
    folder.mkdir()
    parent = subprocess.Popen([sys.executable, str(script), str(folder)], stderr=subprocess.DEVNULL)
    pids: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while not pids:
            assert parent.poll() is None and time.monotonic() < deadline
            pids = [int(p.name) for p in folder.iterdir()]
            time.sleep(0.05)
        time.sleep(0.3)  # well inside the busy call
        assert not _gone(pids[0])
        parent.kill()
        parent.wait()
        t0 = time.monotonic()
        while not _gone(pids[0]) and time.monotonic() - t0 < 5:
            time.sleep(0.02)
        return time.monotonic() - t0
    finally:
        parent.kill()
        for pid in pids:
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_pool_workers_exit_within_a_second_of_their_parent(tmp_path: Path) -> None:
    """Before: 8-40 s.  The worker is inside a long GIL-holding call when its parent is killed."""
    elapsed = _worker_lifetime_after_kill(tmp_path, HOLDER)
    assert elapsed < 1.0, f"the worker still ran {elapsed:.2f} s after its parent was killed"


CLUSTER_HOLDER = """
import os, sys, time
from distributed import Client
from cosim.study import runner

if __name__ == "__main__":
    cluster = runner.local_cluster(1)
    client = Client(cluster)
    pids = list(client.run(os.getpid).values())
    busy = client.submit(sum, range(10**11))  # a long call that holds the worker's GIL
    time.sleep(1.0)
    for pid in pids:
        open(os.path.join(sys.argv[1], str(pid)), "w").close()
    time.sleep(600)
"""


def test_dask_workers_exit_within_a_second_of_their_study(tmp_path: Path) -> None:
    """A LocalCluster a study starts (``runner.local_cluster``): its worker process, busy in a long
    GIL-holding call, dies with the study process (its ``dask_setup`` preload asks for the
    parent-death signal) instead of running on until Dask notices (before: 5 s and more)."""
    elapsed = _worker_lifetime_after_kill(tmp_path, CLUSTER_HOLDER)
    assert elapsed < 1.0, f"the Dask worker still ran {elapsed:.2f} s after its study process was killed"
