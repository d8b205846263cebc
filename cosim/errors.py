"""Errors a user can cause and fix.  The CLI prints them as one line, no traceback."""

from __future__ import annotations


class CosimError(Exception):
    """Base class of every user-facing error: the message is one line."""


class InputError(CosimError):
    """A malformed or non-physical input file: names the file, the key and what is expected."""

    def __init__(self, source: str, key: str, expected: str) -> None:
        self.source, self.key, self.expected = source, key, expected
        super().__init__(f"{source}: {key}: {expected}")


class BuildError(CosimError):
    """An FMU could not be built (missing compiler, compile failure)."""


class SimulationError(CosimError):
    """A run stopped: divergence or an FMU error.  Names unit, variable and time."""

    def __init__(self, unit: str, variable: str, time: float, what: str) -> None:
        self.unit, self.variable, self.time, self.what = unit, variable, time, what
        super().__init__(f"unit '{unit}', variable '{variable}', t = {time:.6g} s: {what}")


class CosimIOError(CosimError):
    """A file-system or I/O failure the user can fix (read-only directory, full disk, a device as output).

    The CLI prints it as one line and exits with 3 (docs/reliability.md).
    """


class OutputError(CosimIOError):
    """An output path that cannot be written: a directory, a device, a FIFO, no permission, no space."""


class CacheError(CosimIOError):
    """A cached artefact that fails its SHA-256 check and cannot be rebuilt (its source is absent)."""


class LockError(CosimIOError):
    """An output or study store held by another process."""
