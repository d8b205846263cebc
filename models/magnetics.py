"""Magnetic elements as point dipoles (docs/physics.md, "Point dipoles"; paper §II-B, §III-A, eqs. 3-6).

Pure functions, backend-neutral (see :mod:`cosim_models.vec`): vectors are
``(3, ...)`` numpy arrays or CasADi 3-vectors.  Units: positions and offsets
[m], moments [A·m²], fields [T], forces [N], torques [N·m], energies [J].

Conventions: ``r = p2 - p1`` points from the source dipole ``m1`` to the
dipole ``m2`` that feels the field.
"""

from __future__ import annotations

import math
from typing import Any

from . import MU0
from . import vec as v
from .block import Var

PERMANENT_MAGNET = (
    Var("remanence", "T", "remanent flux density B_r", check="nonnegative"),
    Var("diameter", "m", "cylinder diameter", check="positive"),
    Var("height", "m", "cylinder height (along the magnetisation)", check="positive"),
    Var("mass", "kg", "magnet mass", check="nonnegative"),
    Var("contact_radius", "m", "contact radius of the element (sphere contact model)", check="nonnegative"),
)
"""The parameters of a cylindrical permanent magnet (its parameter file's schema)."""

K_DIPOLE = MU0 / (4.0 * math.pi)
"""μ0/4π [T·m/A]."""


def dipole_field(m1: v.Vec, r: v.Vec) -> v.Vec:
    """Field B [T] of dipole ``m1`` [A·m²] at offset ``r`` [m] (paper eq. 3)."""
    r2 = v.dot(r, r)
    rn = v.sqrt(r2)
    r3 = r2 * rn
    r5 = r3 * r2
    mr = v.dot(m1, r)
    return v.add(v.scale(3.0 * K_DIPOLE * mr / r5, r), v.scale(-K_DIPOLE / r3, m1))


def dipole_force(m1: v.Vec, m2: v.Vec, r: v.Vec) -> v.Vec:
    """Force F [N] on dipole ``m2`` from dipole ``m1``, ``r = p2 - p1`` [m] (paper eq. 4)."""
    r2 = v.dot(r, r)
    r5 = r2 * r2 * v.sqrt(r2)
    m1r = v.dot(m1, r)
    m2r = v.dot(m2, r)
    m12 = v.dot(m1, m2)
    c = 3.0 * K_DIPOLE / r5
    return v.add(
        v.scale(c * (m12 - 5.0 * m1r * m2r / r2), r),
        v.scale(c * m1r, m2),
        v.scale(c * m2r, m1),
    )


def dipole_torque(m1: v.Vec, m2: v.Vec, r: v.Vec) -> v.Vec:
    """Torque τ = m2 × B1 [N·m] on dipole ``m2`` about its own centre (paper eq. 5)."""
    return v.cross(m2, dipole_field(m1, r))


def dipole_energy(m1: v.Vec, m2: v.Vec, r: v.Vec) -> Any:
    """Potential energy U = -m2·B1 [J] of ``m2`` in the field of ``m1``."""
    return -v.dot(m2, dipole_field(m1, r))


def cylinder_volume(diameter: float, height: float) -> float:
    """Volume [m³] of a cylinder of ``diameter`` [m] and ``height`` [m]."""
    return math.pi * (0.5 * diameter) ** 2 * height


def remanent_magnetisation(remanence: float) -> float:
    """M_r = B_r/μ0 [A/m] from the remanence B_r [T] (paper eq. 6)."""
    return remanence / MU0


def permanent_magnet_moment(remanence: float, volume: float) -> float:
    """Moment magnitude m = (B_r/μ0)·V [A·m²] of a uniformly magnetised magnet."""
    return remanent_magnetisation(remanence) * volume


def electromagnet_moment(
    current: Any,
    turns: float,
    area: float,
    core_remanence: float,
    core_volume: float,
    core_current_scale: float,
) -> Any:
    """Signed moment along the coil axis [A·m²] of a cored electromagnet.

    ``m = N·i·S + M_r·V_core·tanh(i / i_ref)`` with M_r = B_r/μ0 (docs/physics.md, "Magnet and electromagnet moments").
    The solenoid term is the paper's ``N i S``; the core term is the paper's
    remanence estimate ``M_r V`` made to follow the sign of the current and to
    vanish smoothly at ``i = 0`` (a soft core magnetises along the coil field),
    so reversing the current reverses the whole moment.  ``i_ref`` [A]
    (``core_current_scale``) is the current at which the core reaches
    tanh(1) ≈ 76 % of its remanent moment.
    """
    solenoid = turns * current * area
    core = remanent_magnetisation(core_remanence) * core_volume * v.tanh(current / core_current_scale)
    return solenoid + core


def ucore_gap_field(current: Any, turns: float, gap: Any) -> Any:
    """Gap field B_g = μ0 N i / (2 l_g) [T] of a U-core magnet (paper §III-B)."""
    return MU0 * turns * current / (2.0 * gap)


def ucore_force(current: Any, turns: float, gap_area: float, gap: Any) -> Any:
    """Attraction F = μ0 N² i² A_g / (4 l_g²) [N] of a U-core magnet on a plate."""
    return MU0 * turns**2 * current**2 * gap_area / (4.0 * gap**2)
