"""Unpack an FMU once, into a directory named by the SHA-256 of the FMU file.

Every unit used to extract its FMU into a fresh temporary directory (and a crashed run left
``cosim-*`` directories behind in /tmp).  :func:`unpacked` extracts each distinct FMU file once
into ``<cache>/<sha256>/`` and reuses it afterwards: the FMU file's SHA-256 is computed on
every call and must match both the directory's name and the ``.sha256`` marker written after a
complete extraction, so an edited FMU gets a new directory and a half-written one is never
used.  Extraction goes to a temporary sibling that is renamed into place, so concurrent runs
(a study's worker processes) cannot see a partial tree.

The cache is ``$COSIM_UNPACK_DIR`` if set, else ``$XDG_CACHE_HOME/cosim/unpacked`` (default
``~/.cache/cosim/unpacked``).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from cosim.errors import CosimError

MARKER = ".sha256"
"""The file written last into an unpacked FMU: the SHA-256 of the FMU it came from."""


def cache_dir() -> Path:
    """Where unpacked FMUs live (module docstring)."""
    env = os.environ.get("COSIM_UNPACK_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "cosim" / "unpacked"


def sha256(path: Path) -> str:
    """The SHA-256 (hex) of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def unpacked(fmu: Path | str) -> Path:
    """The directory holding the extracted ``fmu`` (extracted now if not cached yet)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise CosimError(f"{fmu}: FMU file not found")
    digest = sha256(fmu)
    root = cache_dir()
    target = root / digest
    marker = target / MARKER
    if marker.is_file() and marker.read_text().strip() == digest:
        return target
    root.mkdir(parents=True, exist_ok=True)
    if target.exists():  # incomplete or foreign content: extract afresh
        shutil.rmtree(target, ignore_errors=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{digest[:12]}-", dir=root))
    try:
        try:
            with zipfile.ZipFile(fmu) as z:
                z.extractall(tmp)
        except zipfile.BadZipFile:
            raise CosimError(f"{fmu}: not an FMU (not a zip archive)") from None
        (tmp / MARKER).write_text(digest + "\n")
        try:
            os.rename(tmp, target)
        except OSError:  # another process put it in place first
            if not (marker.is_file() and marker.read_text().strip() == digest):
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


__all__ = ["MARKER", "cache_dir", "sha256", "unpacked"]
