"""Coil sizing: turns, wire and core size -> R20, L, mass, heat capacity, thermal resistance
(docs/design.md, "Winding formulas").

Pure functions, backend-neutral (numpy floats or CasADi symbols: only ``+ - * /``, powers,
``tanh`` and ``exp``).  Units: lengths [m], masses [kg], resistances [Ω], inductances [H],
heat capacities [J/K], thermal resistances [K/W], currents [A], temperatures [K], times [s].

The coil is a round-wire winding of ``turns`` N turns of enamelled copper wire of bare diameter
``d_w`` (overall diameter ``d_o`` with its enamel) on a bobbin of wall ``t_b`` around a
cylindrical soft-iron core of diameter ``d_c`` and length ``l_c``; the winding has the core's
length.  The material constants (:data:`MATERIALS`) are in
``models/catalogues/winding_materials.toml`` with their sources; every formula below cites its
own.

* winding cross-section ``A_w = N d_o² / f`` (``f``: fill factor relative to the square cell
  d_o² of one turn; orthocyclic ≈ 0.9, random ≈ 0.7-0.8), build ``t_w = A_w / l_c``;
* outer diameter ``D = d_c + 2 t_b + 2 t_w``; mean turn length ``l_t = π (d_c + 2 t_b + t_w)``;
* wire length ``ℓ = N l_t``; ``R20 = ρ20 ℓ / (π d_w²/4)``;
* copper mass ``ρ_Cu ℓ π d_w²/4``, core mass ``ρ_Fe π d_c²/4 l_c``;
  heat capacity ``C_th = m_Cu c_Cu + m_Fe c_Fe`` (winding and core at one temperature);
* thermal resistance to ambient ``R_th = 1 / (h A_s)``, ``A_s = π D l_c + 2 π D²/4`` (outer
  surface, natural convection and radiation lumped into ``h``);
* inductance of an open-cored solenoid ``L = μ_app μ0 N² S / l_c``, ``S = π d_c²/4``
  (``μ_app``: apparent permeability of the short open rod);
* the core's magnetisation current scale follows the magnetising field ``H = N i / l_c``:
  ``i_ref = i_ref,0 (N_0 / N) (l_c / l_0)`` from the paper coil's estimate ``i_ref,0`` at
  N_0 = 1200, l_0 = 20 mm.
"""

from __future__ import annotations

import math
import tomllib
from typing import Any

import casadi as ca
import numpy as np

from . import MODELS_DIR, MU0, T_REF
from .vec import is_symbolic

CATALOGUES_DIR = MODELS_DIR / "catalogues"
"""Design catalogues: magnet grades, standard magnet sizes, wire gauges, insulation classes, materials."""


def _materials() -> dict[str, float]:
    """The constants of ``winding_materials.toml`` in SI (their sources stay in the file)."""
    raw = tomllib.loads((CATALOGUES_DIR / "winding_materials.toml").read_text())["values"]
    si = {"kg/m3": 1.0, "J/(kg.K)": 1.0, "Ohm.m": 1.0, "W/(m2.K)": 1.0, "1": 1.0, "mm": 1e-3, "A": 1.0}
    return {name: float(v["value"]) * si[v["unit"]] for name, v in raw.items()}


MATERIALS = _materials()
"""Material constants [SI]: ``rho_cu`` (resistivity at 20 °C), ``density_cu``, ``density_fe``,
``c_cu``, ``c_fe``, ``fill_factor``, ``bobbin_wall``, ``h_surface``, ``mu_apparent``,
``core_current_scale_0``, ``turns_0``, ``length_0``."""


def winding_build(turns: Any, d_o: Any, l_c: Any, fill: float | None = None) -> Any:
    """Radial build t_w [m] of ``turns`` turns of overall diameter ``d_o`` [m] on a length ``l_c`` [m]."""
    f = MATERIALS["fill_factor"] if fill is None else fill
    return turns * d_o**2 / (f * l_c)


def coil_properties(turns: Any, d_w: Any, d_o: Any, d_c: Any, l_c: Any) -> dict[str, Any]:
    """Every derived property of the coil (module docstring): ``R20`` [Ω], ``L`` [H],
    ``mass`` [kg], ``mass_copper`` [kg], ``mass_core`` [kg], ``C_th`` [J/K], ``R_th`` [K/W],
    ``outer_diameter`` [m], ``wire_length`` [m], ``area`` [m²] (core cross-section S),
    ``core_volume`` [m³], ``core_current_scale`` [A].

    ``turns`` [1], ``d_w`` bare and ``d_o`` overall wire diameter [m], core diameter ``d_c`` and
    length ``l_c`` [m]."""
    m = MATERIALS
    t_w = winding_build(turns, d_o, l_c)
    inner = d_c + 2.0 * m["bobbin_wall"]
    outer = inner + 2.0 * t_w
    wire_length = turns * math.pi * (inner + t_w)
    copper_area = math.pi * d_w**2 / 4.0
    area = math.pi * d_c**2 / 4.0
    core_volume = area * l_c
    mass_cu = m["density_cu"] * wire_length * copper_area
    mass_fe = m["density_fe"] * core_volume
    surface = math.pi * outer * l_c + 2.0 * math.pi * outer**2 / 4.0
    return {
        "R20": m["rho_cu"] * wire_length / copper_area,
        "L": m["mu_apparent"] * MU0 * turns**2 * area / l_c,
        "mass": mass_cu + mass_fe,
        "mass_copper": mass_cu,
        "mass_core": mass_fe,
        "C_th": mass_cu * m["c_cu"] + mass_fe * m["c_fe"],
        "R_th": 1.0 / (m["h_surface"] * surface),
        "outer_diameter": outer,
        "wire_length": wire_length,
        "area": area,
        "core_volume": core_volume,
        "core_current_scale": m["core_current_scale_0"] * (m["turns_0"] / turns) * (l_c / m["length_0"]),
    }


AGM_STEPS = 10
"""Arithmetic-geometric-mean steps of :func:`nagaoka` (quadratic convergence: machine precision
for D/l up to about 10 in 6 steps)."""


def nagaoka(diameter: Any, length: Any) -> Any:
    """Nagaoka's coefficient K_N [1] of a current sheet of ``diameter`` and ``length`` [m],
    backend-neutral (a fixed number of AGM steps, so CasADi can differentiate it): the formula of
    :func:`cosim_models.magnetics.nagaoka_coefficient`,
    ``K_N = 4 / (3π k') [k'²/k² (K(k) − E(k)) + E(k) − k]``, ``k² = D²/(D² + l²)``."""
    m = diameter**2 / (diameter**2 + length**2)
    k = _sqrt(m)
    kp = length / _sqrt(diameter**2 + length**2)
    a, b, c = 1.0, _sqrt(1.0 - m), k
    total, power = 0.5 * c * c, 0.5
    for _ in range(AGM_STEPS):
        a, b, c = 0.5 * (a + b), _sqrt(a * b), 0.5 * (a - b)
        power *= 2.0
        total = total + power * c * c
    big_k = math.pi / (2.0 * a)
    big_e = big_k * (1.0 - total)
    return 4.0 / (3.0 * math.pi * kp) * ((kp * kp / m) * (big_k - big_e) + big_e - k)


def soft_iron_core(
    turns: Any,
    core_diameter: Any,
    outer_diameter: Any,
    length: Any,
    core_volume: Any,
    saturation: float,
    permeability: float,
) -> tuple[Any, Any]:
    """``(M_s V [A·m²], i_s [A])`` of the ``soft_iron`` core law (docs/physics.md, "Core laws"),
    backend-neutral: :func:`cosim_models.magnetics.soft_iron_constants` of the parameter set a
    design writes (``area`` = the core's cross-section, so the winding's diameter is the core's;
    ``diameter`` = the coil's outer diameter, from which that function takes the demagnetising
    factor).  ``m_core = M_s V tanh(i / i_s)``, ``i_s = M_s V / (dm/di)``,
    ``dm/di = V K_N(d_c/l) (N/l) χ / (1 + N_m χ)``, ``N_m = 1 − K_N(D/l)``, χ = μ_r − 1."""
    field_per_current = nagaoka(core_diameter, length) * turns / length
    chi = permeability - 1.0
    demag = 1.0 - nagaoka(outer_diameter, length)
    slope = core_volume * field_per_current * chi / (1.0 + demag * chi)
    m_sat = saturation / MU0 * core_volume
    return m_sat, m_sat / slope


def duty_peak_temperature(
    current: Any,
    R20: Any,
    alpha: float,
    C_th: Any,
    R_th: Any,
    T_amb: float,
    hold: float,
    duty: float,
) -> Any:
    """Peak winding temperature [K] of the lumped coil (docs/physics.md, "Coil circuit") held at a
    constant ``current`` [A] for ``hold`` [s] out of every ``hold / duty`` [s], in the periodic
    steady state (``duty = 1``: a single hold from ambient).

    With θ = T - T_amb, on: ``C θ' = P0 - g θ`` with ``P0 = i² R(T_amb)`` and the net conductance
    ``g = 1/R_th - i² R20 α`` (a hotter winding has a larger R and a larger i² R); off:
    ``C θ' = -θ / R_th``.  One hold from θ_0 ends at ``θ_0 a + P0 t_on φ(g t_on / C) / C`` with
    ``a = exp(-g t_on / C)`` and ``φ(x) = (1 - e^-x)/x`` (smooth through g = 0, so a winding that
    would run away if held for ever is still fine for a short hold); a pause multiplies θ by
    ``b = exp(-t_off / (R_th C))``.  The periodic peak is ``P0 t_on φ / (C (1 - a b))``; it
    exists while ``a b < 1`` (:func:`duty_growth`)."""
    p0 = current**2 * R20 * (1.0 + alpha * (T_amb - T_REF))
    g = runaway_conductance(current, R20, alpha, R_th)
    x = g * hold / C_th
    a = _exp(-x)
    b = 0.0 if duty >= 1.0 else _exp(-(hold / duty - hold) / (R_th * C_th))
    return T_amb + p0 * hold / C_th * _phi(x) / (1.0 - a * b)


def duty_growth(current: Any, R20: Any, alpha: float, C_th: Any, R_th: Any, hold: float, duty: float) -> Any:
    """a·b of :func:`duty_peak_temperature`: the factor by which one period multiplies the winding's
    excess temperature; at or above 1 the winding warms from cycle to cycle without bound."""
    g = runaway_conductance(current, R20, alpha, R_th)
    b = 0.0 if duty >= 1.0 else _exp(-(hold / duty - hold) / (R_th * C_th))
    return _exp(-g * hold / C_th) * b


def schedule_temperatures(
    segments: list[tuple[Any, Any]],
    R20: Any,
    alpha: float,
    C_th: Any,
    R_th: Any,
    T_amb: float,
    period: float | None,
) -> tuple[list[Any], Any]:
    """Winding temperatures [K] at the end of each segment of a piecewise-constant current
    schedule, in the periodic steady state, and the growth factor of one period [1].

    ``segments``: ``(current [A], duration [s])`` held one after the other from the start of
    every period of ``period`` [s]; the rest of the period the current is off (``period`` None:
    a single run of the schedule from ambient, as ``duty = 1`` there).  Each segment is
    the hold of :func:`duty_peak_temperature`: ``θ_k = a_k θ_(k-1) + c_k`` with
    ``a_k = exp(-g_k t_k / C)``, ``c_k = P_k t_k φ(g_k t_k / C) / C``, and the pause multiplies θ
    by ``b = exp(-t_off / (R_th C))``.  Over a period θ maps to ``A b θ + b B`` (A = Π a_k,
    B the heating of the segments from θ = 0), so the periodic start is ``b B / (1 - A b)``.
    Within a segment θ moves monotonically (towards P_k / g_k), so the peak is the largest of
    the returned temperatures.  The growth factor ``A b`` must stay below 1 (:func:`duty_growth`).
    One segment of duration ``hold`` with ``period = hold / duty`` (None for ``duty = 1``) is
    :func:`duty_peak_temperature`.
    """
    gains, heats = [], []
    for current, duration in segments:
        p0 = current**2 * R20 * (1.0 + alpha * (T_amb - T_REF))
        x = runaway_conductance(current, R20, alpha, R_th) * duration / C_th
        gains.append(_exp(-x))
        heats.append(p0 * duration / C_th * _phi(x))
    on = sum((duration for _, duration in segments), start=0.0)
    b = 0.0 if period is None else _exp(-(period - on) / (R_th * C_th))
    total_gain: Any = 1.0
    heat: Any = 0.0
    for a, c in zip(gains, heats, strict=True):
        heat = heat * a + c
        total_gain = total_gain * a
    growth = total_gain * b
    theta = b * heat / (1.0 - growth)
    ends = []
    for a, c in zip(gains, heats, strict=True):
        theta = a * theta + c
        ends.append(T_amb + theta)
    return ends, growth


def runaway_conductance(current: Any, R20: Any, alpha: float, R_th: Any) -> Any:
    """Net thermal conductance g = 1/R_th - i² R20 α [W/K] of a current-held winding (> 0: a
    steady state exists when the current is held for ever)."""
    return 1.0 / R_th - current**2 * R20 * alpha


def _phi(x: Any) -> Any:
    """(1 - e^-x)/x, by its series near 0 (backend-neutral)."""
    small = 1.0 - x / 2.0 + x * x / 6.0
    if is_symbolic(x):
        return ca.if_else(ca.fabs(x) < 1e-4, small, (1.0 - ca.exp(-x)) / ca.if_else(x == 0, 1.0, x))
    x = np.asarray(x, dtype=float)
    safe = np.where(np.abs(x) < 1e-4, 1.0, x)
    return np.where(np.abs(x) < 1e-4, small, (1.0 - np.exp(-safe)) / safe)


def _sqrt(x: Any) -> Any:
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def _exp(x: Any) -> Any:
    return ca.exp(x) if is_symbolic(x) else np.exp(x)
