"""Part types: one module per kind of scene part, registered in :data:`REGISTRY`.

Each module declares its scene-table schema, its parameter-file schema, its builder and its
report hooks as one :class:`~cosim.parts.base.PartType` named ``PART``.  Adding a part type
means adding one module and one line here (docs/architecture.md, "Adding a part type").
"""

from __future__ import annotations

from cosim.core.schema import Field
from cosim.parts import coil, finger, magnetics, permanent_magnet, plate
from cosim.parts.base import PartType

REGISTRY: dict[str, PartType] = {
    part.name: part
    for part in (
        finger.PART,
        coil.PART,
        permanent_magnet.PART,
        plate.PART,
        magnetics.PART,
    )
}
"""Every part type by its scene ``type`` name (the order of error messages and of the report)."""

PARAMETER_SCHEMAS: dict[str, dict[str, Field]] = {
    **{name: part.parameters for name, part in REGISTRY.items() if part.parameters is not None},
    "current_driver": coil.DRIVER_PARAMETERS,
}
"""The schema of every kind of parameter file: one per part type that has one, plus the
current driver of a current-driven coil."""


def build_order() -> list[PartType]:
    """The part types in the order the assembly builds them (a coil needs its finger's pose, a
    plate its coil's, a magnet its plate's, the magnetic block every element's)."""
    return sorted(REGISTRY.values(), key=lambda part: part.stage)


__all__ = ["PARAMETER_SCHEMAS", "REGISTRY", "PartType", "build_order"]
