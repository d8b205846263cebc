"""The FMI ``<UnitDefinitions>`` element of a set of unit strings (FMI 2.0 and 3.0 share it).

Each unit becomes ``<Unit name=...><BaseUnit m=.. kg=.. .../></Unit>`` with the SI base-unit
exponents and the factor of :func:`cosim.core.quantities.parse` (exponent 0 and factor 1 are
left out, as the standard's defaults).  Used by the project's CasADi FMUs
(:mod:`cosim.assembly.build`) and the exported FMUs (:mod:`cosim.export.model_description`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable

from cosim.core import quantities

BASE_UNIT_ATTRS = ("m", "kg", "s", "A", "K", "rad")
"""The ``BaseUnit`` attributes, in the order of the dimension tuple of :func:`quantities.parse`."""


def unit_definitions(units: Iterable[str]) -> ET.Element | None:
    """The ``UnitDefinitions`` element of the distinct non-empty ``units`` (sorted); None if none."""
    names = sorted({u for u in units if u})
    if not names:
        return None
    defs = ET.Element("UnitDefinitions")
    for name in names:
        parsed = quantities.parse(name)
        unit = ET.SubElement(defs, "Unit", {"name": name})
        attrs = {a: str(e) for a, e in zip(BASE_UNIT_ATTRS, parsed.dims, strict=True) if e}
        if parsed.factor != 1.0:
            attrs["factor"] = repr(parsed.factor)
        ET.SubElement(unit, "BaseUnit", attrs)
    return defs


__all__ = ["BASE_UNIT_ATTRS", "unit_definitions"]
