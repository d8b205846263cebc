"""Parameter sets: TOML data files, each value with its unit and its source.

Format (``models/parameters/NAME.toml``)::

    description = "..."
    [values]
    R20 = { value = 25.0, unit = "Ohm", source = "estimate: ..." }

Every value must carry ``unit`` and ``source`` (a reference, ``estimate: ...``
or ``calibrated to ...``).  Values are converted to SI on load and checked
against the schema of the part type that uses them (declared once, by the part type's
model variables: :data:`cosim.parts.PARAMETER_SCHEMAS`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from cosim.core import limits
from cosim.core.schema import Field, quantity
from cosim.errors import InputError
from cosim.parts import PARAMETER_SCHEMAS, parameter_choices
from cosim.parts.base import resolve_parameters as resolve

SCHEMAS = PARAMETER_SCHEMAS
"""The schema of every kind of parameter file, declared by the part types (:mod:`cosim.parts`)."""


@dataclass
class ParameterSet:
    """SI values of a parameter file, with units, sources and the file's text."""

    name: str
    kind: str
    path: Path
    values: dict[str, float]
    units: dict[str, str]
    sources: dict[str, str]
    text: str
    overrides: dict[str, float] = field(default_factory=dict)
    file_values: dict[str, float] = field(default_factory=dict)
    """The file's own values (SI), before the scene's overrides: what an FMU is built from."""
    choices: dict[str, str] = field(default_factory=dict)
    """The file's named choices (schema fields of kind ``str``, e.g. a coil's ``core_law``):
    ``{ value = "NAME", source = "..." }``, or the field's default when absent."""

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def load(
    name_or_path: str,
    kind: str,
    source: str = "<scene>",
    key: str = "parameters",
    overrides: dict[str, object] | None = None,
) -> ParameterSet:
    """Load and validate the parameter set for a part of type ``kind``.

    ``overrides`` (from a scene's ``params`` table or ``--set``) replace
    values; each is a ``{value, unit}`` table checked like the file's own.
    """
    path = resolve(name_or_path, source, key)
    text = limits.read_text(path, "parameter file")
    where = str(path)
    data = limits.parse_toml(text, where)
    extra = sorted(set(data) - {"description", "values"})
    if extra:
        raise InputError(where, extra[0], "unknown key (allowed: description, values)")
    if not isinstance(data.get("description"), str):
        raise InputError(where, "description", "missing description string")
    values = data.get("values")
    if not isinstance(values, dict):
        raise InputError(where, "values", "missing [values] table")
    schema = SCHEMAS[kind]
    named = parameter_choices(kind)
    unknown = sorted(set(values) - set(schema) - set(named))
    if unknown:
        allowed = ", ".join([*schema, *named])
        raise InputError(
            where, f"values.{unknown[0]}", f"unknown parameter for a {kind} (allowed: {allowed})"
        )
    out: dict[str, float] = {}
    units: dict[str, str] = {}
    sources: dict[str, str] = {}
    choices = {
        name: _choice(where, f"values.{name}", fld, values.get(name), sources) for name, fld in named.items()
    }
    for name, fld in schema.items():
        key_ = f"values.{name}"
        if name not in values:
            raise InputError(where, key_, f"missing parameter ({fld.unit})")
        raw = values[name]
        if not isinstance(raw, dict) or not isinstance(raw.get("source"), str) or not raw["source"].strip():
            raise InputError(
                where,
                key_,
                "every value needs a source (a reference, 'estimate: ...' or 'calibrated to ...')",
            )
        out[name] = quantity(where, key_, fld, raw)
        units[name] = fld.unit
        sources[name] = raw["source"]
    file_values = dict(out)
    applied: dict[str, float] = {}
    for name, raw in (overrides or {}).items():
        key_ = f"{key.rsplit('.', 1)[0]}.params.{name}"
        if name not in schema:
            raise InputError(source, key_, f"unknown parameter for a {kind} (allowed: {', '.join(schema)})")
        out[name] = applied[name] = quantity(source, key_, schema[name], raw)
        sources[name] = f"scene override (was: {sources[name]})"
    return ParameterSet(path.stem, kind, path, out, units, sources, text, applied, file_values, choices)


def _choice(where: str, key: str, fld: Field, raw: object, sources: dict[str, str]) -> str:
    """A named choice ``{ value = "NAME", source = "..." }`` (absent: the field's default)."""
    name = key.split(".", 1)[1]
    if raw is None:
        if fld.required:
            raise InputError(where, key, f"missing choice (one of {', '.join(fld.choices)})")
        sources[name] = "default (not in the file)"
        return str(fld.default)
    if not isinstance(raw, dict) or set(raw) != {"value", "source"} or not isinstance(raw["source"], str):
        raise InputError(where, key, 'expected { value = "NAME", source = "..." }')
    if raw["value"] not in fld.choices:
        raise InputError(where, key, f"expected one of {', '.join(fld.choices)}, got {raw['value']!r}")
    if not raw["source"].strip():
        raise InputError(where, key, "every value needs a source")
    sources[name] = raw["source"]
    return str(raw["value"])
