"""Part types: one module per kind of scene part, registered in :data:`REGISTRY`.

Each module declares its scene-table schema, its parameter-file schema, its builder and its
report hooks as one :class:`~cosim.parts.base.PartType` named ``PART``.  Adding a part type
means adding one module and one line here (docs/architecture.md, "Adding a part type"); every
other layer reads the registry when it is used (:data:`SCENE_SCHEMAS`,
:data:`PARAMETER_SCHEMAS`, :func:`report_schema`, :func:`build_order`), so nothing else changes.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

from cosim.core.schema import Field
from cosim.parts import coil, finger, fmu, hand, held_object, magnetics, permanent_magnet, plate
from cosim.parts.base import PartType

REGISTRY: dict[str, PartType] = {
    part.name: part
    for part in (
        finger.PART,
        coil.PART,
        permanent_magnet.PART,
        plate.PART,
        magnetics.PART,
        fmu.PART,
        hand.PART,
        held_object.PART,
        held_object.CONTACT_PART,
    )
}
"""Every part type by its scene ``type`` name (the order of error messages and of the report)."""

OTHER_PARAMETER_SCHEMAS: dict[str, dict[str, Field]] = {"current_driver": coil.DRIVER_PARAMETERS}
"""Parameter-file kinds that are not a part type: the current driver of a current-driven coil."""


class _SceneSchemas(Mapping[str, dict[str, Field]]):
    """Part type name -> its ``[parts.NAME]`` schema, read from :data:`REGISTRY` on each use."""

    def __getitem__(self, kind: str) -> dict[str, Field]:
        return REGISTRY[kind].scene

    def __iter__(self) -> Iterator[str]:
        return iter(REGISTRY)

    def __len__(self) -> int:
        return len(REGISTRY)


class _ParameterSchemas(Mapping[str, dict[str, Field]]):
    """Parameter-file kind -> its schema: every part type that has one, and the other kinds."""

    def _all(self) -> dict[str, dict[str, Field]]:
        own = {name: p.parameters for name, p in REGISTRY.items() if p.parameters is not None}
        return {**own, **OTHER_PARAMETER_SCHEMAS}

    def __getitem__(self, kind: str) -> dict[str, Field]:
        return self._all()[kind]

    def __iter__(self) -> Iterator[str]:
        return iter(self._all())

    def __len__(self) -> int:
        return len(self._all())


def parameter_choices(kind: str) -> dict[str, Field]:
    """The named choices (``str`` fields) of a parameter-file kind, e.g. the coil's ``core_law``."""
    part = REGISTRY.get(kind)
    return dict(part.parameter_choices or {}) if part is not None else {}


SCENE_SCHEMAS: Mapping[str, dict[str, Field]] = _SceneSchemas()
PARAMETER_SCHEMAS: Mapping[str, dict[str, Field]] = _ParameterSchemas()
GENERIC_REPORT = {
    "tip": Field("str", required=False, default="", doc="'part.port': the fingertip position (tip_position)"),
    "force": Field("str", required=False, default="", doc="'part.port': the force on it (magnetic_force)"),
}
"""The ``[report]`` keys that belong to no part type: two ``part.port`` endpoints."""


def report_schema() -> dict[str, Field]:
    """The ``[report]`` table's schema: the generic endpoints and each part type's report key."""
    keys = {p.report_key: p.report_field for p in REGISTRY.values() if p.report_key and p.report_field}
    return {**GENERIC_REPORT, **keys}


def build_order() -> list[PartType]:
    """The part types in the order the assembly builds them (a coil needs its finger's pose, a
    plate its coil's, a magnet its plate's, the magnetic block every element's)."""
    return sorted(REGISTRY.values(), key=lambda part: part.stage)


__all__ = [
    "GENERIC_REPORT",
    "PARAMETER_SCHEMAS",
    "REGISTRY",
    "SCENE_SCHEMAS",
    "PartType",
    "build_order",
    "parameter_choices",
    "report_schema",
]
