"""Units: parse unit strings, convert to SI, check dimensions.

A unit string is a product of factors separated by ``*`` or ``.`` and
``/`` (left to right), each a symbol with an optional SI prefix and an
optional integer exponent (``m2``, ``m^2``, ``s-1``): ``N.m/rad``,
``kg*m/s^2``, ``J/K``, ``mm``, ``kPa``.  ``1`` is dimensionless.  ``degC``
is accepted for temperatures (an affine unit) as a value's unit only.

Dimensions are exponents of (m, kg, s, A, K, rad).  The radian is kept as its
own dimension so that a stiffness in N·m/rad cannot be confused with a torque.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache

_DIMS = ("m", "kg", "s", "A", "K", "rad")


def _d(**kw: int) -> tuple[int, ...]:
    return tuple(kw.get(name, 0) for name in _DIMS)


# symbol -> (factor to SI, dimension)
_UNITS: dict[str, tuple[float, tuple[int, ...]]] = {
    "1": (1.0, _d()),
    "m": (1.0, _d(m=1)),
    "g": (1e-3, _d(kg=1)),
    "s": (1.0, _d(s=1)),
    "min": (60.0, _d(s=1)),
    "h": (3600.0, _d(s=1)),
    "A": (1.0, _d(A=1)),
    "K": (1.0, _d(K=1)),
    "rad": (1.0, _d(rad=1)),
    "deg": (3.141592653589793 / 180.0, _d(rad=1)),
    "N": (1.0, _d(kg=1, m=1, s=-2)),
    "Pa": (1.0, _d(kg=1, m=-1, s=-2)),
    "bar": (1e5, _d(kg=1, m=-1, s=-2)),
    "J": (1.0, _d(kg=1, m=2, s=-2)),
    "W": (1.0, _d(kg=1, m=2, s=-3)),
    "V": (1.0, _d(kg=1, m=2, s=-3, A=-1)),
    "Ohm": (1.0, _d(kg=1, m=2, s=-3, A=-2)),
    "H": (1.0, _d(kg=1, m=2, s=-2, A=-2)),
    "T": (1.0, _d(kg=1, s=-2, A=-1)),
    "Wb": (1.0, _d(kg=1, m=2, s=-2, A=-1)),
}
_PREFIX = {"k": 1e3, "M": 1e6, "c": 1e-2, "m": 1e-3, "u": 1e-6, "µ": 1e-6, "n": 1e-9}
_FACTOR = re.compile(r"^([^\d^\-]+)(?:\^?(-?\d+))?$")


MAX_EXPONENT = 12
"""Largest |exponent| of a unit factor (``m^12``): beyond it a prefix overflows the float range."""
MAX_UNIT_LENGTH = 200
"""Longest unit string."""


class UnitError(ValueError):
    """A unit string that cannot be parsed."""


@dataclass(frozen=True)
class Unit:
    factor: float
    dims: tuple[int, ...]

    def same_dimension(self, other: Unit) -> bool:
        return self.dims == other.dims


def _symbol(sym: str) -> tuple[float, tuple[int, ...]]:
    if sym in _UNITS:
        return _UNITS[sym]
    if len(sym) > 1 and sym[0] in _PREFIX and sym[1:] in _UNITS and sym[1:] != "1":
        f, d = _UNITS[sym[1:]]
        return _PREFIX[sym[0]] * f, d
    raise UnitError(f"unknown unit symbol '{sym}'")


@lru_cache(maxsize=512)
def parse(unit: str) -> Unit:
    """Parse ``unit`` into an SI factor and a dimension vector."""
    text = unit.strip().replace(" ", "")
    if not text:
        raise UnitError("empty unit")
    if len(text) > MAX_UNIT_LENGTH:
        raise UnitError(f"unit string of {len(text)} characters (at most {MAX_UNIT_LENGTH})")
    factor, dims = 1.0, [0] * len(_DIMS)
    sign = 1
    for token in re.split(r"([*./])", text):
        if token in ("*", "."):
            sign = 1
            continue
        if token == "/":
            sign = -1
            continue
        if not token:
            raise UnitError(f"malformed unit '{unit}'")
        if token == "1":
            continue
        match = _FACTOR.match(token)
        if not match:
            raise UnitError(f"malformed unit factor '{token}' in '{unit}'")
        f, d = _symbol(match.group(1))
        if len(match.group(2) or "") > 3 or abs(int(match.group(2) or 1)) > MAX_EXPONENT:
            raise UnitError(f"exponent of '{token}' in '{unit}' beyond +-{MAX_EXPONENT}")
        exp = int(match.group(2) or 1) * sign
        try:
            factor *= f**exp
        except OverflowError:
            raise UnitError(f"the scale of unit '{unit}' is beyond the float range") from None
        dims = [a + b * exp for a, b in zip(dims, d, strict=True)]
    if not (math.isfinite(factor) and factor > 0):
        raise UnitError(f"the scale of unit '{unit}' is beyond the float range")
    return Unit(factor, tuple(dims))


def to_si(value: float, unit: str, expected: str) -> float:
    """``value`` in ``unit`` converted to the SI unit ``expected``.

    Raises :class:`UnitError` if the dimensions differ.  ``degC`` converts to K.
    """
    if unit == "degC":
        if parse(expected).dims != _d(K=1):
            raise UnitError(f"degC is a temperature, expected [{expected}]")
        return (value + 273.15) / parse(expected).factor
    got, want = parse(unit), parse(expected)
    if got.dims != want.dims:
        raise UnitError(f"unit [{unit}] is not compatible with [{expected}]")
    return value * got.factor / want.factor


def compatible(a: str, b: str) -> bool:
    """True when units ``a`` and ``b`` denote the same quantity with the same scale."""
    ua, ub = parse(a), parse(b)
    return ua.dims == ub.dims and abs(ua.factor / ub.factor - 1.0) < 1e-12
