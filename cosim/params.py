"""Parameter sets: TOML data files, each value with its unit and its source.

Format (``models/parameters/NAME.toml``)::

    description = "..."
    [values]
    R20 = { value = 25.0, unit = "Ohm", source = "estimate: ..." }

Every value must carry ``unit`` and ``source`` (a reference, ``estimate: ...``
or ``calibrated to ...``).  Values are converted to SI on load and checked
against the schema of the part type that uses them.
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from cosim_models import PARAMETERS_DIR

from .errors import InputError
from .schema import Field, quantity

F = Field

COIL = {
    "turns": F("quantity", "1", "positive"),
    "area": F("quantity", "m2", "positive"),
    "core_remanence": F("quantity", "T", "nonnegative"),
    "core_volume": F("quantity", "m3", "nonnegative"),
    "core_current_scale": F("quantity", "A", "positive"),
    "R20": F("quantity", "Ohm", "positive"),
    "alpha": F("quantity", "1/K", "nonnegative"),
    "L": F("quantity", "H", "positive"),
    "C_th": F("quantity", "J/K", "positive"),
    "R_th": F("quantity", "K/W", "positive"),
    "T_amb": F("quantity", "K", "positive"),
    "T_limit": F("quantity", "K", "positive"),
    "mass": F("quantity", "kg", "nonnegative"),
    "length": F("quantity", "m", "positive"),
    "diameter": F("quantity", "m", "positive"),
    "contact_radius": F("quantity", "m", "nonnegative"),
}
MAGNET = {
    "remanence": F("quantity", "T", "nonnegative"),
    "diameter": F("quantity", "m", "positive"),
    "height": F("quantity", "m", "positive"),
    "mass": F("quantity", "kg", "nonnegative"),
    "contact_radius": F("quantity", "m", "nonnegative"),
}
FINGER = {
    "segments": F("quantity", "1", "positive"),
    "segment_length": F("quantity", "m", "positive"),
    "segment_mass": F("quantity", "kg", "positive"),
    "k_flex": F("quantity", "N.m/rad", "positive"),
    "k_lat": F("quantity", "N.m/rad", "positive"),
    "d_flex": F("quantity", "N.m.s/rad", "nonnegative"),
    "d_lat": F("quantity", "N.m.s/rad", "nonnegative"),
    "bend_per_pressure": F("quantity", "rad/Pa", ""),
}
PLATE = {
    "mass": F("quantity", "kg", "positive"),
    "thickness": F("quantity", "m", "positive"),
    "table_stiffness": F("quantity", "N/m", "positive"),
    "table_damping": F("quantity", "N.s/m", "nonnegative"),
}
SCHEMAS = {"coil": COIL, "permanent_magnet": MAGNET, "finger": FINGER, "plate": PLATE}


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

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def resolve(name_or_path: str, source: str, key: str) -> Path:
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        return path
    bundled = PARAMETERS_DIR / f"{name_or_path}.toml"
    if bundled.exists():
        return bundled
    known = ", ".join(sorted(p.stem for p in PARAMETERS_DIR.glob("*.toml")))
    raise InputError(
        source, key, f"unknown parameter set '{name_or_path}' (bundled: {known}, or a path to a .toml file)"
    )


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
    text = path.read_text()
    where = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(where, "<file>", f"invalid TOML ({exc})") from None
    extra = sorted(set(data) - {"description", "values"})
    if extra:
        raise InputError(where, extra[0], "unknown key (allowed: description, values)")
    if not isinstance(data.get("description"), str):
        raise InputError(where, "description", "missing description string")
    values = data.get("values")
    if not isinstance(values, dict):
        raise InputError(where, "values", "missing [values] table")
    schema = SCHEMAS[kind]
    unknown = sorted(set(values) - set(schema))
    if unknown:
        raise InputError(
            where, f"values.{unknown[0]}", f"unknown parameter for a {kind} (allowed: {', '.join(schema)})"
        )
    out: dict[str, float] = {}
    units: dict[str, str] = {}
    sources: dict[str, str] = {}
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
    applied: dict[str, float] = {}
    for name, raw in (overrides or {}).items():
        key_ = f"{key.rsplit('.', 1)[0]}.params.{name}"
        if name not in schema:
            raise InputError(source, key_, f"unknown parameter for a {kind} (allowed: {', '.join(schema)})")
        out[name] = applied[name] = quantity(source, key_, schema[name], raw)
        sources[name] = f"scene override (was: {sources[name]})"
    return ParameterSet(path.stem, kind, path, out, units, sources, text, applied)
