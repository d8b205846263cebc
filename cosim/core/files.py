"""Files: output-path checks, atomic writes, locks and SHA-256 (docs/reliability.md, "Files, caches and outputs").

Every file cosim writes goes through :func:`atomic_write`: the bytes go to a
temporary file with a per-process name (``.NAME.PID.RANDOM.tmp``) in the
target's own directory (so the rename stays on one file system), are flushed
to disk (``fsync``), and the temporary file is renamed over the final name;
the directory is fsynced too.  On any error the temporary file is removed, so
a reader sees the old file or the new one, never a torn one, and a process
killed mid-write leaves only a hidden temporary file (removed by the next
write once its process is gone).

Outputs go only to regular files: :func:`check_output` refuses directories,
devices, FIFOs and sockets (also behind a symlink), a parent that is not a
directory, and a read-only or non-writable directory, each with one line
(:class:`~cosim.errors.OutputError`, exit code 3 on the command line).  A file
name taken from data (a scene's or a study's ``name``) becomes one safe path
component with :func:`safe_name`, never a path.

:func:`lock` is an exclusive advisory lock (``flock``) on a hidden lock file
next to the protected path, re-entrant within one process; a second process
waits up to ``wait`` seconds and then gets a one-line
:class:`~cosim.errors.LockError` naming the holder's pid.

All functions raise :class:`~cosim.errors.CosimIOError` subclasses for I/O
failures, never a bare ``OSError``.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import os
import re
import secrets
import stat
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import BinaryIO

from cosim.errors import CosimIOError, LockError, OutputError

CHUNK_BYTES = 1 << 20
"""Read size of :func:`sha256_file` [bytes]."""
LOCK_POLL_SECONDS = 0.05
"""How often a waiting :func:`lock` retries [s]."""
NAME_MAX_CHARS = 120
"""Longest file-name component :func:`safe_name` returns [characters]."""
_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")
_HELD: dict[str, int] = {}
"""Lock files this process holds, with their nesting depth (:func:`lock` is re-entrant)."""


def sha256_file(path: str | Path) -> str:
    """SHA-256 (hex) of the file at ``path``, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK_BYTES):
            h.update(chunk)
    return h.hexdigest()


def safe_name(text: str, default: str = "unnamed") -> str:
    """``text`` as one file-name component: runs of characters other than letters, digits and
    ``._+-`` become ``_``; leading dots and underscores go (no hidden files, no ``..``)."""
    name = _UNSAFE.sub("_", str(text)).lstrip("._")[:NAME_MAX_CHARS]
    return name or default


def kind(mode: int) -> str:
    """What a ``st_mode`` is, in words ("a directory", "a FIFO", ...)."""
    for test, word in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISREG, "a regular file"),
    ):
        if test(mode):
            return word
    return "not a regular file"


def io_error(path: str | Path, what: str, exc: OSError) -> OutputError:
    """An :class:`OSError` while writing ``path`` as one line (``no space left on device``, ...)."""
    reason = exc.strerror or type(exc).__name__
    if exc.errno == errno.ENOSPC:
        reason = "no space left on device"
    elif exc.errno == errno.EROFS:
        reason = "read-only file system"
    return OutputError(f"{path}: cannot write the {what}: {reason.lower()}")


def _read_only(path: Path) -> bool:
    try:
        return bool(os.statvfs(path).f_flag & os.ST_RDONLY)
    except OSError:
        return False


def _check_parent(path: Path, what: str) -> None:
    """The nearest existing ancestor of ``path`` is a directory this process may write into."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():
            raise OutputError(f"{path}: cannot write the {what}: {parent} is a dangling symlink")
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write the {what}: {parent} is not a directory")
    if _read_only(parent):
        raise OutputError(f"{path}: cannot write the {what}: {parent} is on a read-only file system")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{path}: cannot write the {what}: no permission to write into {parent}")


def check_output(path: str | Path, what: str = "output") -> Path:
    """``path`` if it can be an output file: absent or a regular file (a symlink counts as its
    target, and the target is returned), in a writable directory.  Raises :class:`OutputError`.

    Refused: a path ending in a separator, a directory, a device (``/dev/null``), a FIFO, a socket,
    a parent that is not a directory, a read-only file system."""
    text = os.fspath(path)
    if not text or text.endswith(os.sep):
        raise OutputError(f"{text or '(empty)'}: the {what} must be a file path, not a directory")
    p = Path(text)
    try:
        st = os.stat(p)  # follows symlinks: the kind of the target is what counts
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise io_error(p, what, exc) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{text}: is {kind(st.st_mode)}; the {what} must be a regular file (or a new path)")
    if p.is_symlink():
        p = Path(os.path.realpath(p))
    _check_parent(p, what)
    return p


def _stale_temporaries(target: Path) -> None:
    """Remove temporary files of :func:`atomic_write` for ``target`` whose process is gone."""
    for tmp in target.parent.glob(f".{glob_escape(target.name)}.*.tmp*"):
        parts = tmp.name[len(target.name) + 2 :].split(".")
        if not parts or not parts[0].isdigit():
            continue
        pid = int(parts[0])
        if pid == os.getpid() or alive(pid):
            continue
        with suppress(OSError):
            tmp.unlink()


def glob_escape(name: str) -> str:
    """``name`` with the glob metacharacters ``*?[`` escaped."""
    return re.sub(r"([*?\[])", r"[\1]", name)


def alive(pid: int) -> bool:
    """Does process ``pid`` exist?"""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def temporary_name(target: Path, suffix: str = "") -> Path:
    """A per-process temporary path next to ``target`` (hidden; ``suffix`` kept at the end)."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp{suffix}")


def fsync_dir(path: Path) -> None:
    """Flush a directory entry (a rename) to disk; file systems that cannot do it are skipped."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise
    finally:
        os.close(fd)


def _replace(tmp: Path, target: Path, what: str) -> None:
    """Rename ``tmp`` over ``target`` unless ``target`` became something other than a regular file."""
    with suppress(FileNotFoundError):
        st = os.lstat(target)
        if not (stat.S_ISREG(st.st_mode) or stat.S_ISLNK(st.st_mode)):
            raise OutputError(f"{target}: is {kind(st.st_mode)}; the {what} was not written over it")
    os.replace(tmp, target)


@contextmanager
def _staged(path: str | Path, what: str, keep_suffix: bool = False) -> Iterator[tuple[Path, Path]]:
    """``(target, temporary)`` for an atomic write of ``path``: the directory made, stale temporaries
    of earlier runs removed, the temporary (with the target's suffix if ``keep_suffix``) removed
    afterwards whatever happens; I/O failures become one :class:`OutputError`."""
    target = check_output(path, what)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(target, what, exc) from None
    _stale_temporaries(target)
    tmp = temporary_name(target, target.suffix if keep_suffix else "")
    try:
        yield target, tmp
    except OSError as exc:
        raise io_error(target, what, exc) from None
    finally:
        with suppress(OSError):
            tmp.unlink()


def _install(tmp: Path, target: Path, what: str) -> None:
    """Rename the written, fsynced ``tmp`` over ``target`` and flush the directory entry."""
    _replace(tmp, target, what)
    fsync_dir(target.parent)


def atomic_write(path: str | Path, writer: Callable[[BinaryIO], object], what: str = "output") -> Path:
    """Write ``path`` through ``writer(file)`` atomically (see the module docstring); returns the
    final path.  I/O failures (full disk, read-only, permission) become one :class:`OutputError`."""
    with _staged(path, what) as (target, tmp):
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(fd, "wb") as f:
            writer(f)
            f.flush()
            os.fsync(f.fileno())
        _install(tmp, target, what)
    return target


def atomic_write_bytes(path: str | Path, data: bytes | memoryview, what: str = "output") -> Path:
    """:func:`atomic_write` of a byte string."""
    return atomic_write(path, lambda f: f.write(data), what)


def atomic_write_text(path: str | Path, text: str, what: str = "output") -> Path:
    """:func:`atomic_write` of a text (UTF-8)."""
    return atomic_write_bytes(path, text.encode(), what)


@contextmanager
def atomic_path(path: str | Path, what: str = "output") -> Iterator[Path]:
    """For writers that want a file name (matplotlib): yields a temporary path with the same suffix
    in the target's directory; on success it is fsynced and renamed over ``path`` (if it was
    written at all), on error removed."""
    with _staged(path, what, keep_suffix=True) as (target, tmp):
        yield tmp
        if tmp.exists():
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            _install(tmp, target, what)


def lock_path(path: str | Path) -> Path:
    """The lock file that guards ``path``: ``.NAME.lock`` in the same directory."""
    p = Path(path)
    return p.with_name(f".{p.name}.lock")


def _holder(fd: int) -> str:
    with suppress(OSError, ValueError):
        text = os.pread(fd, 32, 0).decode().strip()
        if text.isdigit():
            return f" (pid {text})"
    return ""


def _try_lock(lp: Path, what: str) -> tuple[int | None, str | None]:
    """One attempt: ``(fd, None)`` locked; ``(None, holder)`` held by another process (``holder``:
    its pid in words, maybe ""); ``(None, None)`` the file was replaced meanwhile: try again."""
    try:
        fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise io_error(lp, f"lock file of the {what}", exc) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _holder(fd)
        os.close(fd)
        return None, holder
    try:
        same = os.fstat(fd).st_ino == os.stat(lp).st_ino
    except FileNotFoundError:
        same = False  # the holder removed it on release: lock the new one
    if not same:
        os.close(fd)
        return None, None
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd, None


@contextmanager
def lock(path: str | Path, what: str = "output", wait: float = 0.0) -> Iterator[None]:
    """Hold the exclusive lock of ``path`` (see :func:`lock_path`) for the ``with`` block.

    Re-entrant in one process.  Another process holding it: retry for ``wait`` seconds, then
    :class:`LockError`.  The lock file is removed on release."""
    lp = lock_path(path)
    key = os.path.abspath(lp)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    try:
        lp.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise io_error(path, what, exc) from None
    deadline = time.monotonic() + wait
    while True:
        fd, holder = _try_lock(lp, what)
        if fd is not None:
            break
        if holder is None:
            continue  # replaced between open and lock: at once again
        if time.monotonic() >= deadline:
            raise LockError(
                f"{path}: the {what} is being written by another cosim process{holder}; "
                "wait for it to finish or choose another --out"
            )
        time.sleep(LOCK_POLL_SECONDS)
    _HELD[key] = 1
    try:
        yield
    finally:
        del _HELD[key]
        with suppress(OSError):
            os.unlink(lp)  # while still locked: a process waiting on the old file sees it is gone
        os.close(fd)


def check_input(path: str | Path, what: str = "file") -> Path:
    """``path`` if it is an existing regular file (a symlink counts as its target); else a one-line
    :class:`CosimIOError` (a FIFO or a device would block or never end)."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise CosimIOError(f"{p}: {what} not found") from None
    except OSError as exc:
        raise CosimIOError(f"{p}: cannot read the {what}: {(exc.strerror or str(exc)).lower()}") from None
    if not stat.S_ISREG(st.st_mode):
        raise CosimIOError(f"{p}: is {kind(st.st_mode)}; the {what} must be a regular file")
    return p


__all__ = [
    "atomic_path",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_input",
    "check_output",
    "io_error",
    "kind",
    "lock",
    "lock_path",
    "safe_name",
    "sha256_file",
    "temporary_name",
]
