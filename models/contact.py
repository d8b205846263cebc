"""Unilateral spring-damper contact between element centres (docs/physics.md, "Objects, table and contact").

Two magnetic elements cannot interpenetrate: when their centre distance
``|r|`` falls below the contact distance ``d_c`` [m] a normal force pushes
them apart.  With penetration ``δ = d_c - |r|`` and its rate ``δ'``::

    F_n = max(0, k δ + c δ')   for δ > 0,  else 0

(Kelvin-Voigt, clamped so that contact never pulls).  The contact is stiff by
design: it is one of the stiff cases of the co-simulation.
"""

from __future__ import annotations

from typing import Any

from . import vec as v


def contact_force(r: v.Vec, dv: v.Vec, distance: Any, stiffness: Any, damping: Any) -> v.Vec:
    """Normal contact force [N] on element 2.

    ``r = p2 - p1`` [m], ``dv = v2 - v1`` [m/s], contact ``distance`` [m],
    ``stiffness`` [N/m], ``damping`` [N·s/m].  The force on element 1 is the
    opposite (Newton's third law, exactly).
    """
    rn = v.sqrt(v.dot(r, r))
    depth = distance - rn
    rate = -v.dot(dv, r) / rn
    magnitude = v.where(depth > 0, v.fmax(stiffness * depth + damping * rate, 0.0), 0.0)
    return v.scale(magnitude / rn, r)
