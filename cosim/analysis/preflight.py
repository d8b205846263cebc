"""Checks of an assembled scene at its initial state, before the first macro step (docs/reliability.md).

The master is started once (every unit initialised, inputs made consistent, no
step taken) and the magnetic units' ``distance_A_B`` and ``gap_A_B`` outputs are
read: two elements at the same point (a dipole field is singular there) or
overlapping by more than :data:`OVERLAP_TOLERANCE` of their contact radii are an
:class:`~cosim.errors.InputError` naming both parts, instead of a run that
diverges and blames the macro step.  The units are left to be initialised again
by the run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cosim.errors import InputError
from cosim.master import Master, MasterSettings

if TYPE_CHECKING:
    from cosim.assembly.builder import Assembly
    from cosim.config.scene import Scene

OVERLAP_TOLERANCE = 0.5
"""Largest initial penetration accepted, as a fraction of the smaller contact radius (a scene may start
in contact, pressed by its static load; a body half inside the other is a placement error)."""


def _pairs(scene: Scene) -> list[tuple[str, str, str]]:
    """``(magnetics part, element a, element b)`` of every element pair of every magnetics part."""
    out = []
    for name, part in scene.parts.items():
        if part["type"] == "magnetics":
            els = list(part["elements"])
            out += [(name, a, b) for i, a in enumerate(els) for b in els[i + 1 :]]
    return out


def check_bodies(scene: Scene, assembly: Assembly, settings: MasterSettings) -> None:
    """Coincident or overlapping magnetic elements at the initial state: one-line InputError."""
    pairs = _pairs(scene)
    if not pairs:
        return
    master = Master(
        list(assembly.units),
        list(assembly.connections),
        settings,
        assembly.fixed_inputs,
        list(assembly.monitors),
    )
    master.start()
    for unit_name, a, b in pairs:
        unit = master.units.get(unit_name)
        if unit is None:
            continue
        names = list(unit.outputs_)
        values = master.outputs_of(unit_name)
        offsets = np.cumsum([0] + [unit.outputs_[n].size for n in names])
        out = {n: values[offsets[i] : offsets[i + 1]] for i, n in enumerate(names)}
        distance = out.get(f"distance_{a}_{b}")
        gap = out.get(f"gap_{a}_{b}")
        if distance is None or gap is None:
            continue
        d, g = float(distance[0]), float(gap[0])
        radii = d - g  # gap = distance - (r_a + r_b)
        where = f"parts.{a} and parts.{b}"
        if not np.isfinite(d) or d <= 1e-9:
            raise InputError(
                scene.source,
                f"parts.{unit_name}.elements",
                f"{where} start at the same point (distance {d:.3g} m): check their offset/position",
            )
        smaller = min(_radius(assembly, a), _radius(assembly, b))
        if g < -OVERLAP_TOLERANCE * (smaller if smaller > 0 else radii):
            raise InputError(
                scene.source,
                f"parts.{unit_name}.elements",
                f"{where} start overlapping: centres {d * 1e3:.3g} mm apart, less than their contact "
                f"radii {radii * 1e3:.3g} mm (penetration {-g * 1e3:.3g} mm): check their offset/position",
            )


def _radius(assembly: Assembly, element: str) -> float:
    pset = assembly.parameter_sets.get(element)
    return float(pset.values.get("contact_radius", 0.0)) if pset is not None else 0.0
