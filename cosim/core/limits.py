"""Size, magnitude and cost limits of every input (docs/reliability.md).

An input file is read only when it is a regular file below :data:`MAX_INPUT_BYTES`
(a FIFO, a device, a directory or a huge file is refused before it is opened),
decoded as UTF-8 and parsed as TOML no deeper than :data:`MAX_DEPTH` tables; each
failure is one :class:`~cosim.errors.InputError` naming the file.  Every number
must be finite, and every SI quantity must lie within the magnitude limit of its
dimension (:func:`magnitude_limit`): a soft hand is centimetres, volts and
newtons, and values many orders beyond that only overflow the models.  Runs are
bounded by :data:`MAX_MACRO_STEPS`, studies by :data:`MAX_CASES`; both can be
lifted explicitly (``--allow-large``), with a printed cost estimate.
"""

from __future__ import annotations

import math
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from cosim.errors import InputError

MAX_INPUT_BYTES = 1_000_000
"""Largest scene, study, parameter or spec file read [bytes] (the bundled ones are < 10 kB)."""
MAX_DEPTH = 32
"""Deepest nesting of tables and arrays in an input file (the bundled ones: 4)."""
MAX_MACRO_STEPS = 1_000_000
"""Most macro steps (or output samples) of one run without ``--allow-large`` (a bundled scene: <= 6000)."""
MAX_CASES = 10_000
"""Most cases of one study without ``--allow-large``."""
MAX_LEVELS = MAX_CASES
"""Most levels of one swept parameter (checked before they are generated)."""
SECONDS_PER_STEP = 4e-3
"""Wall time of one macro step for the cost estimate [s]: measured, guidance (1200 steps in 5 s, 2 cores)."""
SECONDS_PER_CASE = 5.0
"""Wall time of one study case for the cost estimate [s]: measured, a 0.3 s guidance case with one worker."""

# magnitude limit of an SI quantity by its dimension (exponents of m, kg, s, A, K, rad)
_MAGNITUDE: dict[tuple[int, ...], float] = {
    (1, 0, 0, 0, 0, 0): 1e2,  # length [m]: a hand on a bench is < 1 m
    (0, 1, 0, 0, 0, 0): 1e3,  # mass [kg]
    (0, 0, 1, 0, 0, 0): 1e7,  # time [s]: 4 months
    (0, 0, 0, 1, 0, 0): 1e4,  # current [A]
    (0, 0, 0, 0, 1, 0): 1e5,  # temperature [K]
    (0, 0, 0, 0, 0, 1): 1e4,  # angle [rad]
    (1, 0, -1, 0, 0, 0): 1e4,  # velocity [m/s]
    (2, 1, -3, -1, 0, 0): 1e5,  # voltage [V]
    (1, 1, -2, 0, 0, 0): 1e7,  # force [N]
    (0, 1, -2, 0, 0, 0): 1e12,  # stiffness [N/m]
    (0, 1, -1, 0, 0, 0): 1e9,  # damping [N.s/m]
    (-1, 1, -2, 0, 0, 0): 1e12,  # pressure, modulus [Pa]
    (0, 1, -2, -1, 0, 0): 1e3,  # flux density [T]
}
_DEFAULT_MAGNITUDE = 1e15


def magnitude_limit(dims: tuple[int, ...]) -> float:
    """The largest accepted ``|value|`` of an SI quantity of dimension ``dims``."""
    return _MAGNITUDE.get(tuple(dims), _DEFAULT_MAGNITUDE)


def read_text(path: Path, what: str = "input file") -> str:
    """The text of ``path`` if it is a regular UTF-8 file below :data:`MAX_INPUT_BYTES` (else InputError)."""
    source = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(source, "<file>", f"{what} not found") from None
    except OSError as exc:
        raise InputError(source, "<file>", f"cannot be read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file (a device, FIFO or socket)"
        raise InputError(source, "<file>", f"expected a regular {what}, got {kind}")
    if st.st_size > MAX_INPUT_BYTES:
        raise InputError(
            source,
            "<file>",
            f"{what} of {st.st_size} bytes is larger than the limit of {MAX_INPUT_BYTES} bytes",
        )
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)
    except OSError as exc:
        raise InputError(source, "<file>", f"cannot be read ({exc.strerror})") from None
    if len(data) > MAX_INPUT_BYTES:
        raise InputError(source, "<file>", f"{what} is larger than the limit of {MAX_INPUT_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(
            source, "<file>", f"not a UTF-8 text file (byte {exc.start}): expected TOML"
        ) from None


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """``text`` parsed as TOML, no deeper than :data:`MAX_DEPTH`, every number finite (else InputError)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(source, "<file>", f"invalid TOML ({exc})") from None
    except (RecursionError, ValueError) as exc:
        raise InputError(
            source, "<file>", f"invalid TOML ({type(exc).__name__}: too deep or too large)"
        ) from None
    check_tree(data, source)
    return data


def check_tree(data: Any, source: str, prefix: str = "") -> None:
    """Nesting no deeper than :data:`MAX_DEPTH`; every number finite and within float range (iterative)."""
    stack: list[tuple[str, Any, int]] = [(prefix, data, 0)]
    while stack:
        key, node, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise InputError(source, key or "<top>", f"nested deeper than {MAX_DEPTH} tables or arrays")
        if isinstance(node, dict):
            stack.extend((f"{key}.{k}" if key else str(k), v, depth + 1) for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((f"{key}[{i}]", v, depth + 1) for i, v in enumerate(node))
        elif isinstance(node, bool):
            continue
        elif isinstance(node, int | float):
            check_finite(source, key, node)


def check_finite(source: str, key: str, value: float) -> float:
    """``value`` as a finite float (a NaN, an inf or an integer beyond the float range is an InputError)."""
    try:
        x = float(value)
    except OverflowError:
        raise InputError(
            source, key, "expected a finite number, got an integer beyond the float range"
        ) from None
    if not math.isfinite(x):
        raise InputError(source, key, f"expected a finite number, got {value}")
    return x


def check_magnitude(source: str, key: str, x: float, dims: tuple[int, ...], unit: str) -> None:
    """``|x|`` (SI, dimension ``dims``, unit ``unit``) within :func:`magnitude_limit` (else InputError)."""
    limit = magnitude_limit(dims)
    if abs(x) > limit:
        raise InputError(
            source, key, f"expected |value| <= {limit:g} [{unit}], got {x:.3g} [{unit}] (magnitude limit)"
        )


def check_steps(n_steps: float, allow_large: bool, what: str = "run") -> None:
    """At most :data:`MAX_MACRO_STEPS` macro steps unless ``allow_large`` (one line with a cost estimate)."""
    from cosim.errors import CosimError

    if not math.isfinite(n_steps):
        raise CosimError(f"the {what} has no finite number of macro steps (stop time / step = {n_steps})")
    if n_steps > MAX_MACRO_STEPS and not allow_large:
        raise CosimError(
            f"the {what} needs {n_steps:.3g} macro steps, more than the limit {MAX_MACRO_STEPS:g} "
            f"(about {n_steps * SECONDS_PER_STEP:.3g} s of wall time and {n_steps * 800:.3g} bytes of samples): "
            "use a larger step or a shorter stop time, or --allow-large"
        )


def check_cases(n_cases: float, source: str, allow_large: bool) -> None:
    """At most :data:`MAX_CASES` study cases unless ``allow_large`` (one line with a cost estimate)."""
    if n_cases > MAX_CASES and not allow_large:
        raise InputError(
            source,
            "parameters",
            f"the study has {int(n_cases)} cases, more than the limit {MAX_CASES} "
            f"(about {n_cases * SECONDS_PER_CASE / 3600:.3g} CPU-hours): use fewer levels or --allow-large",
        )


def cpu_count() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return os.cpu_count() or 1
