"""cosim.core.files: output-path checks, atomic writes, locks, SHA-256 (docs/reliability.md)."""

from __future__ import annotations

import fcntl
import hashlib
import os
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from cosim.core import files
from cosim.errors import CosimIOError, LockError, OutputError


def test_sha256_matches_hashlib_across_chunks(tmp_path: Path) -> None:
    data = os.urandom(files.CHUNK_BYTES * 2 + 123)  # three chunks, the last one partial
    path = tmp_path / "blob"
    path.write_bytes(data)
    assert files.sha256_file(path) == hashlib.sha256(data).hexdigest()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("../../../../x", "x"),
        ("a/b\\c", "a_b_c"),
        (".hidden", "hidden"),
        ("..", "unnamed"),
        ("", "unnamed"),
        ("guidance_soft-landing.v2", "guidance_soft-landing.v2"),
        ("naïve name", "na_ve_name"),
    ],
)
def test_safe_name_is_one_harmless_component(text: str, expected: str) -> None:
    name = files.safe_name(text)
    assert name == expected
    assert os.sep not in name and not name.startswith(".")


def test_check_output_accepts_new_and_regular_files(tmp_path: Path) -> None:
    assert files.check_output(tmp_path / "new" / "deeper" / "x.h5") == tmp_path / "new" / "deeper" / "x.h5"
    regular = tmp_path / "old.h5"
    regular.write_bytes(b"old")
    assert files.check_output(regular) == regular
    link = tmp_path / "link.h5"
    link.symlink_to(regular)
    assert files.check_output(link) == regular.resolve()  # written through the link, at its target


def _refused(path: str | Path, *words: str) -> None:
    with pytest.raises(OutputError) as info:
        files.check_output(path)
    msg = str(info.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_check_output_refuses_what_is_not_a_regular_file(tmp_path: Path) -> None:
    (tmp_path / "dir").mkdir()
    os.mkfifo(tmp_path / "fifo")
    (tmp_path / "to_fifo").symlink_to(tmp_path / "fifo")
    (tmp_path / "file").write_text("x")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    _refused(tmp_path / "dir", "is a directory")
    _refused(f"{tmp_path}/new/", "not a directory")
    _refused(tmp_path / "fifo", "is a FIFO")
    _refused(tmp_path / "to_fifo", "is a FIFO")
    _refused(tmp_path / "file" / "x.h5", "not a directory")
    _refused(tmp_path / "dangling" / "x.h5", "dangling symlink")
    assert stat.S_ISFIFO(os.stat(tmp_path / "fifo").st_mode)  # untouched


def test_check_output_refuses_a_character_device(tmp_path: Path) -> None:
    """A device node like /dev/null (major 1, minor 3), made in tmp_path: never the real one."""
    dev = tmp_path / "null"
    try:
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except OSError as exc:
        pytest.skip(f"cannot create a device node here ({exc.strerror})")
    _refused(dev, "is a character device")
    with pytest.raises(OutputError):
        files.atomic_write_bytes(dev, b"data")
    assert stat.S_ISCHR(os.stat(dev).st_mode)


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"
    target.write_bytes(b"old")
    files.atomic_write_bytes(target, b"new")
    assert target.read_bytes() == b"new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bin"]


def test_atomic_write_failure_keeps_the_old_file_and_cleans_up(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"
    target.write_bytes(b"old")

    def half_then_fail(f: object) -> None:
        f.write(b"half")  # type: ignore[attr-defined]
        raise OSError(28, "No space left on device")

    with pytest.raises(OutputError) as info:
        files.atomic_write(target, half_then_fail, "dataset")
    assert str(info.value) == f"{target}: cannot write the dataset: no space left on device"
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bin"]

    def interrupted(f: object) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        files.atomic_write(target, interrupted)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bin"]


def test_atomic_write_never_renames_over_a_fifo_that_appeared(tmp_path: Path) -> None:
    """The target turns into a FIFO between the check and the rename: refused, FIFO kept."""
    target = tmp_path / "x.bin"

    def make_fifo(f: object) -> None:
        os.mkfifo(target)

    with pytest.raises(OutputError, match="is a FIFO"):
        files.atomic_write(target, make_fifo)
    assert stat.S_ISFIFO(os.lstat(target).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.bin"]


def test_stale_temporaries_of_dead_processes_are_removed(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True)
    dead_pid = int(dead.stdout)
    stale = tmp_path / f".x.bin.{dead_pid}.abcd.tmp"
    mine = tmp_path / f".x.bin.{os.getppid()}.abcd.tmp"  # a live process (pytest's parent)
    stale.write_bytes(b"torn")
    mine.write_bytes(b"in progress")
    files.atomic_write_bytes(target, b"new")
    assert not stale.exists() and mine.exists()


def test_atomic_path_renames_what_the_writer_made(tmp_path: Path) -> None:
    target = tmp_path / "plot.png"
    with files.atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(".")
        tmp.write_bytes(b"png")
    assert target.read_bytes() == b"png"
    with pytest.raises(RuntimeError), files.atomic_path(target) as tmp:
        tmp.write_bytes(b"torn")
        raise RuntimeError("plot failed")
    assert target.read_bytes() == b"png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plot.png"]


def test_lock_is_reentrant_exclusive_and_removed(tmp_path: Path) -> None:
    target = tmp_path / "x.h5"
    with files.lock(target), files.lock(target):  # re-entrant in one process
        assert files.lock_path(target).read_text().strip() == str(os.getpid())
    assert not files.lock_path(target).exists()
    # another open file description holding the flock counts as another process
    fd = os.open(files.lock_path(target), os.O_RDWR | os.O_CREAT)
    os.write(fd, b"424242\n")
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        t0 = time.monotonic()
        with pytest.raises(LockError) as info, files.lock(target, "study store", wait=0.2):
            pass
        assert time.monotonic() - t0 >= 0.2
        msg = str(info.value)
        assert "pid 424242" in msg and "study store" in msg and "\n" not in msg
    finally:
        os.close(fd)


def test_lock_waits_for_a_release(tmp_path: Path) -> None:
    target = tmp_path / "x.h5"
    fd = os.open(files.lock_path(target), os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)

    def release() -> None:
        time.sleep(0.2)
        os.unlink(files.lock_path(target))  # as files.lock does: unlink while held, then close
        os.close(fd)

    threading.Thread(target=release).start()
    t0 = time.monotonic()
    with files.lock(target, wait=5.0):
        waited = time.monotonic() - t0
    assert 0.15 <= waited < 2.0


def test_check_input_refuses_a_fifo_without_blocking(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(CosimIOError, match="is a FIFO"):
        files.check_input(tmp_path / "fifo")
    with pytest.raises(CosimIOError, match="not found"):
        files.check_input(tmp_path / "absent")
