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


# ---------------------------------------------------------------- the soft-iron core law
# docs/physics.md, "Magnet and electromagnet moments" (core laws ``paper`` and ``soft_iron``).

CORE_LAWS = ("paper", "soft_iron")
"""The electromagnet core laws: the paper's remanence law and the induced soft-iron law."""

SOFT_IRON = (
    Var(
        "core_saturation", "T", "saturation polarisation J_s = mu0 M_s of the core material", check="positive"
    ),
    Var(
        "core_permeability", "1", "initial relative permeability mu_r of the core material", check="positive"
    ),
    Var(
        "core_residual",
        "T",
        "residual polarisation of the core after switch-off (soft_iron law)",
        check="nonnegative",
    ),
    Var(
        "core_coercivity",
        "A/m",
        "coercive field H_c: applied field that resets the residual",
        check="positive",
    ),
)
"""Core-material parameters of the ``soft_iron`` law (the coil's parameter file)."""


def _agm_elliptic(m: float) -> tuple[float, float]:
    """Complete elliptic integrals (K(m), E(m)) of parameter m = k² in [0, 1) by the
    arithmetic-geometric mean (Abramowitz & Stegun 17.6); machine precision in < 10 steps."""
    a, b, c = 1.0, math.sqrt(1.0 - m), math.sqrt(m)
    total, power = 0.5 * c * c, 0.5
    for _ in range(64):  # a and b one ulp apart can keep c = (a - b)/2 above 1e-17 a for ever
        if abs(c) <= 1e-17 * a:
            break
        a, b, c = 0.5 * (a + b), math.sqrt(a * b), 0.5 * (a - b)
        power *= 2.0
        total += power * c * c
    k = math.pi / (2.0 * a)
    return k, k * (1.0 - total)


def nagaoka_coefficient(diameter: float, length: float) -> float:
    """Nagaoka's coefficient K_N [1] of a thin cylindrical current sheet of ``diameter`` and ``length`` [m].

    ``L = K_N μ0 N² S / l`` (Nagaoka 1909, J. Coll. Sci. Tokyo 27(6); the elliptic form of
    Lundin 1985, IEEE Trans. Magn. 21(5)): with ``k² = D² / (D² + l²)``, ``k' = l / √(D² + l²)``,
    ``K_N = 4 / (3π k') [k'²/k² (K(k) − E(k)) + E(k) − k]``.  By reciprocity it is also the
    volume average of the sheet's own axial field over the cylinder it encloses, in units of
    ``N i / l``.
    """
    m = diameter**2 / (diameter**2 + length**2)
    k, kp = math.sqrt(m), length / math.sqrt(diameter**2 + length**2)
    big_k, big_e = _agm_elliptic(m)
    return 4.0 / (3.0 * math.pi * kp) * ((kp * kp / m) * (big_k - big_e) + big_e - k)


def cylinder_demagnetising_factor(diameter: float, length: float) -> float:
    """Axial magnetometric demagnetising factor N_m [1] of a uniformly magnetised cylinder.

    ``N_m = 1 − K_N(D/l)``: the uniformly magnetised cylinder is a current sheet of
    surface current M, whose mean field over its volume is ``K_N M``; the exact χ = 0
    factor that Chen, Brug & Goldfarb (1991, IEEE Trans. Magn. 27(4) 3601, Table I) compute
    from inductance formulas.  0.2255 for the paper's Ø13 × 20 mm core.
    """
    return 1.0 - nagaoka_coefficient(diameter, length)


def soft_iron_constants(values: dict[str, float]) -> dict[str, float]:
    """The constants of the ``soft_iron`` core law from a coil's parameter values (SI).

    Uses ``turns`` N, ``area`` S (winding of diameter D_w = 2√(S/π)), ``length`` l (winding and
    core), ``diameter`` D (core), ``core_volume`` V and :data:`SOFT_IRON`.  The winding's mean
    axial field over the core is ``H_a = K_N(D_w/l) N i / l`` (:func:`nagaoka_coefficient`,
    exact when the core fills the winding); the core's induced magnetisation is
    ``M = χ H_a / (1 + N_m χ)``, χ = μ_r − 1, N_m from :func:`cylinder_demagnetising_factor`,
    saturating smoothly at ``M_s = J_s/μ0``:  ``m_core = M_s V tanh(i / i_s)`` with
    ``i_s = M_s V / (dm/di)`` the current at which the linear moment would reach M_s V.

    Returns ``core_saturation_moment`` M_s V [A·m²], ``core_soft_current_scale`` i_s [A],
    ``core_residual_moment`` (J_res/μ0) V [A·m²] and ``core_switch_current`` [A], the current
    whose mean field equals the coercive field H_c.
    """
    n, length = values["turns"], values["length"]
    winding_d = 2.0 * math.sqrt(values["area"] / math.pi)
    field_per_current = nagaoka_coefficient(winding_d, length) * n / length  # [A/m per A]
    chi = values["core_permeability"] - 1.0
    demag = cylinder_demagnetising_factor(values["diameter"], length)
    slope = values["core_volume"] * field_per_current * chi / (1.0 + demag * chi)  # dm/di [A·m²/A]
    m_sat = remanent_magnetisation(values["core_saturation"]) * values["core_volume"]
    return {
        "core_saturation_moment": m_sat,
        "core_soft_current_scale": m_sat / slope,
        "core_residual_moment": remanent_magnetisation(values["core_residual"]) * values["core_volume"],
        "core_switch_current": values["core_coercivity"] / field_per_current,
    }


def core_moment_constants(values: dict[str, float], law: str = "paper") -> tuple[float, float]:
    """``(core_remanence [T], core_current_scale [A])`` to pass to :func:`electromagnet_moment` so
    that it evaluates the core law ``law`` without residual (both laws are ``b tanh(i / c)``).

    ``paper``: the file's ``core_remanence`` and ``core_current_scale``.  ``soft_iron``: the
    saturation polarisation and the current scale of :func:`soft_iron_constants`.
    """
    if law == "paper":
        return values["core_remanence"], values["core_current_scale"]
    if law != "soft_iron":
        raise ValueError(f"unknown core law {law!r} (known: {', '.join(CORE_LAWS)})")
    return values["core_saturation"], soft_iron_constants(values)["core_soft_current_scale"]


def coil_moment(current: Any, values: dict[str, float], law: str = "paper") -> Any:
    """Signed moment [A·m²] of a coil with parameter ``values`` at ``current`` [A] under core law
    ``law``, the residual of the ``soft_iron`` law left out (a steady, switched-on coil)."""
    b, c = core_moment_constants(values, law)
    return electromagnet_moment(current, values["turns"], values["area"], b, values["core_volume"], c)
