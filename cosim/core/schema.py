"""Declared schemas and their validation: every input file is data checked on load.

A schema maps each allowed key to a :class:`Field`.  Unknown keys, missing
required keys, wrong types, unit mismatches and non-physical values are
:class:`~cosim.errors.InputError` s naming the file, the key and what was
expected.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from cosim.core import limits, quantities
from cosim.errors import InputError


@dataclass(frozen=True)
class Field:
    """One key of a schema.

    ``kind``: ``quantity`` (a ``{value, unit}`` table, SI ``unit`` expected),
    ``vector`` (a quantity whose value is a list of ``size`` numbers),
    ``str``, ``bool``, ``int``, ``float`` (plain), ``list`` (of strings),
    ``table`` (a nested table, validated by its owner).
    ``check``: ``positive``, ``nonnegative``, ``unit_interval`` or ``""``.
    """

    kind: str
    unit: str = "1"
    check: str = ""
    required: bool = True
    default: Any = None
    size: int = 3
    choices: tuple[str, ...] = ()
    doc: str = ""
    maximum: float | None = None
    """Largest accepted value of an ``int``/``float`` (``None``: :data:`MAX_PLAIN`, ints :data:`MAX_INT`);
    quantities have the magnitude limit of their dimension (:func:`cosim.core.limits.magnitude_limit`)."""


MAX_INT = 1_000_000
"""Largest plain integer of a schema field without its own ``maximum`` (counts: points, rings, intervals)."""
MAX_PLAIN = 1e15
"""Largest |plain number| of a schema field without its own ``maximum``."""


_CHECKS = {
    "positive": (lambda x: x > 0, "a positive value"),
    "nonnegative": (lambda x: x >= 0, "a non-negative value"),
    "unit_interval": (lambda x: 0 <= x <= 1, "a value in [0, 1]"),
    "": (lambda x: True, "a value"),
}


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check(source: str, key: str, field: Field, x: float) -> None:
    if not math.isfinite(x):
        raise InputError(source, key, f"expected a finite number, got {x}")
    if field.kind in ("quantity", "vector"):
        limits.check_magnitude(source, key, x, quantities.parse(field.unit).dims, field.unit)
    else:
        top = field.maximum if field.maximum is not None else (MAX_INT if field.kind == "int" else MAX_PLAIN)
        if abs(x) > top:
            raise InputError(source, key, f"expected |value| <= {top:g}, got {x:.3g} (magnitude limit)")
    ok, what = _CHECKS[field.check]
    if not ok(x):
        raise InputError(
            source, key, f"expected {what} [{field.unit}], got {x:g} [{field.unit}] (non-physical)"
        )


def quantity(source: str, key: str, field: Field, raw: Any) -> Any:
    """Convert a ``{value, unit}`` table to SI (a float, or a list for vectors)."""
    if (
        not isinstance(raw, dict)
        or set(raw) - {"value", "unit", "source"}
        or "value" not in raw
        or "unit" not in raw
    ):
        raise InputError(source, key, f'expected a table {{ value = ..., unit = "{field.unit}" }}')
    value, unit = raw["value"], raw["unit"]
    if not isinstance(unit, str):
        raise InputError(source, key, "expected the unit as a string")
    try:
        if field.kind == "vector":
            if not isinstance(value, list) or len(value) != field.size or not all(_number(c) for c in value):
                raise InputError(source, key, f"expected a list of {field.size} numbers as value")
            out = [quantities.to_si(limits.check_finite(source, key, c), unit, field.unit) for c in value]
            for c in out:
                if not math.isfinite(c):
                    raise InputError(source, key, "expected finite numbers")
                limits.check_magnitude(source, key, c, quantities.parse(field.unit).dims, field.unit)
            return out
        if not _number(value):
            raise InputError(source, key, f"expected a number as value, got {type(value).__name__}")
        x = quantities.to_si(limits.check_finite(source, key, value), unit, field.unit)
    except quantities.UnitError as exc:
        raise InputError(source, key, f"unit mismatch: {exc}") from None
    _check(source, key, field, x)
    return x


def validate(source: str, prefix: str, table: Any, schema: dict[str, Field]) -> dict[str, Any]:
    """Validate ``table`` against ``schema``; return values in SI with defaults filled."""
    if not isinstance(table, dict):
        raise InputError(source, prefix or "<top>", "expected a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise InputError(
            source, _join(prefix, unknown[0]), f"unknown key (allowed: {', '.join(sorted(schema))})"
        )
    out: dict[str, Any] = {}
    for key, field in schema.items():
        name = _join(prefix, key)
        if key not in table:
            if field.required:
                raise InputError(source, name, f"missing required key ({_describe(field)})")
            out[key] = copy.deepcopy(field.default)  # a table's default is its own, never shared
            continue
        out[key] = _value(source, name, field, table[key])
    return out


def _value(source: str, name: str, field: Field, raw: Any) -> Any:
    """Validate the present value ``raw`` of key ``name`` against ``field``; return it (SI for quantities)."""
    if field.kind in ("quantity", "vector"):
        return quantity(source, name, field, raw)
    if field.kind == "str":
        return _string(source, name, field, raw)
    if field.kind == "bool":
        if not isinstance(raw, bool):
            raise InputError(source, name, f"expected true or false, got {raw!r}")
        return raw
    if field.kind in ("int", "float"):
        return _plain_number(source, name, field, raw)
    if field.kind == "list":
        if not isinstance(raw, list) or not all(isinstance(s, str) for s in raw):
            raise InputError(source, name, "expected a list of strings")
        return list(raw)
    if field.kind == "table":
        if not isinstance(raw, (dict, list)):
            raise InputError(source, name, "expected a table")
        return raw
    if field.kind == "any":
        return raw
    raise AssertionError(field.kind)  # pragma: no cover - schema bug


def _string(source: str, name: str, field: Field, raw: Any) -> str:
    """Validate a ``str`` value (and its ``choices``, if any)."""
    if not isinstance(raw, str):
        raise InputError(source, name, f"expected a string, got {type(raw).__name__}")
    if field.choices and raw not in field.choices:
        raise InputError(source, name, f"expected one of {', '.join(field.choices)}, got '{raw}'")
    return raw


def _plain_number(source: str, name: str, field: Field, raw: Any) -> Any:
    """Validate a plain ``int`` or ``float`` value and its physical check; return it unconverted."""
    if not _number(raw) or (field.kind == "int" and not isinstance(raw, int)):
        raise InputError(
            source,
            name,
            f"expected {'an integer' if field.kind == 'int' else 'a number'}, got {raw!r}",
        )
    _check(source, name, field, limits.check_finite(source, name, raw))
    return raw


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _describe(field: Field) -> str:
    if field.kind in ("quantity", "vector"):
        return f"a quantity in [{field.unit}]" + (f", {field.doc}" if field.doc else "")
    return field.doc or f"a {field.kind}"
