"""Unit strings: parsing, conversion to SI, dimension checks."""

from __future__ import annotations

import math

import pytest

from cosim.core import quantities
from cosim.core.quantities import UnitError, compatible, parse, to_si


@pytest.mark.parametrize(
    "value, unit, expected, si",
    [
        (5.0, "mm", "m", 5e-3),
        (11.875, "mm", "m", 0.011875),
        (10.0, "kPa", "Pa", 1e4),
        (1.5, "bar", "Pa", 1.5e5),
        (0.75, "deg/kPa", "rad/Pa", 0.75 * math.pi / 180.0 / 1e3),
        (90.0, "deg", "rad", math.pi / 2.0),
        (0.3, "N.m/rad", "N.m/rad", 0.3),
        (4.0, "mN.m.s/rad", "N.m.s/rad", 4e-3),
        (133.0, "mm2", "m2", 1.33e-4),
        (2655.0, "mm3", "m3", 2.655e-6),
        (2.9, "g", "kg", 2.9e-3),
        (50.0, "mH", "H", 0.05),
        (1.0, "kg*m/s^2", "N", 1.0),
        (1.0, "N.m", "J", 1.0),
        (2.0, "m.s-2", "m/s2", 2.0),
        (3.0, "W/K", "J/K.s-1", 3.0),  # left to right: J / K, times s^-1
        (3.93e-3, "1/K", "1/K", 3.93e-3),
        (1.0, "min", "s", 60.0),
        (2.0, "h", "s", 7200.0),
        (500.0, "uT", "T", 5e-4),
        (1.0, "cm", "mm", 10.0),
        (1.0, "m", "mm", 1e3),
    ],
)
def test_to_si(value: float, unit: str, expected: str, si: float) -> None:
    assert to_si(value, unit, expected) == pytest.approx(si, rel=1e-14)


@pytest.mark.parametrize("celsius, kelvin", [(20.0, 293.15), (130.0, 403.15), (-273.15, 0.0), (0.0, 273.15)])
def test_degc_converts_to_kelvin(celsius: float, kelvin: float) -> None:
    assert to_si(celsius, "degC", "K") == pytest.approx(kelvin, rel=1e-15, abs=1e-12)


def test_kelvin_differences_are_not_offset() -> None:
    assert to_si(293.15, "K", "K") == 293.15
    assert to_si(1.0, "mK", "K") == pytest.approx(1e-3, rel=1e-15)


def test_parse_factor_and_dimensions() -> None:
    u = parse("N.m/rad")
    # (m, kg, s, A, K, rad)
    assert u.factor == 1.0
    assert u.dims == (2, 1, -2, 0, 0, -1)
    assert parse("mm").factor == pytest.approx(1e-3, rel=1e-15)
    assert parse("mm2").factor == pytest.approx(1e-6, rel=1e-15)
    assert parse("mm^2").dims == parse("m2").dims == (2, 0, 0, 0, 0, 0)
    assert parse("kg").factor == pytest.approx(1.0, rel=1e-15)
    assert parse("1").dims == (0,) * 6
    assert parse(" N . m ").dims == parse("J").dims


@pytest.mark.parametrize(
    "unit, expected",
    [
        ("N.m", "N.m/rad"),  # a torque is not a stiffness: the radian is its own dimension
        ("rad", "1"),
        ("mm", "kg"),
        ("kPa", "N"),
        ("deg/kPa", "rad"),
        ("A", "V"),
        ("m/s", "m/s2"),
        ("degC", "m"),
        ("K", "Pa"),
    ],
)
def test_incompatible_units_raise(unit: str, expected: str) -> None:
    with pytest.raises(UnitError):
        to_si(1.0, unit, expected)


@pytest.mark.parametrize(
    "unit",
    [
        "",
        "furlong",
        "N..m",
        "m/",
        "/s",
        "J/(kg.K)",
        "degC.s",
        "xm",
        "m2.5",
        "kPa^",  # regression: a caret without an exponent used to parse as kPa
        "m^",
    ],
)
def test_malformed_or_unknown_units_raise(unit: str) -> None:
    with pytest.raises(UnitError):
        parse(unit)


def test_unit_error_is_a_value_error() -> None:
    assert issubclass(UnitError, ValueError)
    with pytest.raises(UnitError, match="furlong"):
        to_si(1.0, "furlong", "m")


def test_compatible() -> None:
    assert compatible("N.m", "J")
    assert compatible("kg*m/s^2", "N")
    assert compatible("A.m2", "A.m2")
    assert not compatible("mm", "m")  # same dimension, different scale
    assert not compatible("N.m", "N.m/rad")
    assert not compatible("m", "s")


def test_symbol_table_is_si_coherent() -> None:
    """Derived units in the table are products of the base ones."""
    v, a, w, ohm = parse("V"), parse("A"), parse("W"), parse("Ohm")
    assert tuple(x + y for x, y in zip(v.dims, a.dims, strict=True)) == w.dims
    assert tuple(x - y for x, y in zip(v.dims, a.dims, strict=True)) == ohm.dims
    assert parse("H").dims == parse("Ohm.s").dims
    assert parse("Wb").dims == parse("T.m2").dims == parse("V.s").dims
    assert quantities.parse("Pa").dims == parse("N/m2").dims


def test_degc_to_a_scaled_kelvin_unit() -> None:
    assert to_si(20.0, "degC", "mK") == pytest.approx(293150.0, rel=1e-15)
