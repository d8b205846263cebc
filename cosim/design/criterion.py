"""The cheap success criterion of inverse design: quasi-static capture along the approach path
(docs/design.md, "The capture criterion").

The fingertip carries the coil; the target magnet sits at offset **o** from the tip's initial
position p0.  Near its equilibrium the finger is a linear spring at the tip: a force **F** [N]
at the tip moves it by **C F**, with **C** [m/N] the 3×3 tip compliance of the pressurised
finger under gravity (:func:`tip_state`, from the finger's CasADi static residual).  Along the
straight path p(s) = p0 + s **u** (**u** = **o**/|o|, 0 < s ≤ L = |o| - d_c, d_c the contact
distance) the magnetic pull **F**(s) on the coil would move the tip by **u**·**C F**(s) along
the path.  The tip is *captured* when that is more than the distance already travelled at every
point of the path:

    λ(s) = u·C F(s) / s > 1   for all 0 < s ≤ L,

so no static equilibrium exists before contact (the paper's energy-landscape funnel has no
local minimum on the way).  The *capture margin* is min_s λ(s) - 1 (≥ 0: predicted to close;
0.3: closes with a finger 1.3 times stiffer).  Both moments keep their initial directions (the
coil along the tip axis a0, the target along its scene axis, by default a0).

Everything here is backend-neutral (numpy or CasADi, through :mod:`cosim_models.vec`), so the
NLP (:mod:`cosim.design.optimise`) and the dense numpy check evaluate the same expression.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import MU0
from cosim_models import finger as finger_model
from cosim_models import magnetics as mag
from cosim_models import vec as v

from cosim.config import params as params_mod
from cosim.config.scene import Scene
from cosim.errors import CosimError
from cosim.parts import finger as finger_part

PATH_FRACTIONS = tuple((k + 1) / 12 for k in range(12))
"""Fractions s/L of the path where the NLP imposes the criterion (the dense check uses 400)."""
DENSE = 400
"""Points of the path in the dense numpy evaluation of the margin."""
COMPLIANCE_PROBE = 0.01
"""Tip force [N] of the central differences that give the compliance C."""


@dataclass(frozen=True)
class TipState:
    """The fingertip at rest (coil off): position ``p0`` (3,) [m], axis ``a0`` (3,) [1] and tip
    compliance ``C`` (3, 3) [m/N], at ``pressure`` [Pa] with ``tip_mass`` [kg] mounted."""

    p0: np.ndarray
    a0: np.ndarray
    C: np.ndarray
    pressure: float
    tip_mass: float


def _finger_block(sc: Scene, finger: str, tip_mass: float) -> tuple[Any, int]:
    part = sc.parts[finger]
    pset = params_mod.load(
        part["parameters"], "finger", sc.source, f"parts.{finger}.parameters", part["params"]
    )
    n = finger_part.segments(pset.values)
    values = finger_part.scene_values(sc, finger, pset.values, tip_mass)
    return finger_model.block(values, n), n


def tip_state(sc: Scene, finger: str, pressure: float, tip_mass: float) -> TipState:
    """The rest pose and tip compliance of ``finger`` of scene ``sc`` at ``pressure`` [Pa] with
    ``tip_mass`` [kg] at its tip: static equilibria (Newton on the finger's CasADi static
    residual) without load and with ±:data:`COMPLIANCE_PROBE` N along each axis."""
    key = (sc.source, sc.text, finger, round(float(pressure), 9), round(float(tip_mass), 12))
    if key not in _TIP_STATES:
        _TIP_STATES[key] = _tip_state(sc, finger, float(pressure), float(tip_mass))
    return _TIP_STATES[key]


_TIP_STATES: dict[tuple[str, str, str, float, float], TipState] = {}


_SOLVERS: dict[tuple[int, int], Any] = {}


def _static_solver(n: int, n_params: int) -> Any:
    """Newton on the finger's static residual b(q; pressure, tip force, parameters) = 0 (cached per n)."""
    if (n, n_params) not in _SOLVERS:
        static = finger_model.static_function(n)
        q = ca.SX.sym("q", 2 * n)
        z = ca.SX.sym("z", 4 + n_params)  # pressure, tip force (3), block parameters
        u = ca.vertcat(z[0], z[1:4], ca.DM.zeros(3))
        residual = ca.Function("r", [q, z], [static(q, u, z[4:])])
        _SOLVERS[(n, n_params)] = ca.rootfinder(
            "tip", "newton", residual, {"abstol": 1e-13, "max_iter": 100, "error_on_fail": True}
        )
    return _SOLVERS[(n, n_params)]


def _tip_state(sc: Scene, finger: str, pressure: float, tip_mass: float) -> TipState:
    block, n = _finger_block(sc, finger, tip_mass)
    solver = _static_solver(n, len(block.p0))
    params = np.asarray(block.p0, dtype=float)
    bend = params[block.names("params").index("bend_per_pressure")] * pressure
    start = np.concatenate([np.full(n, bend), np.zeros(n)])  # q_rest, as cosim.parts.finger.equilibrium
    p = ca.DM([pressure, 0, 0, 0, 0, 0, 0])

    def pose(force: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        try:
            qs = np.asarray(solver(start, np.concatenate([[pressure], force, params]))).reshape(-1)
        except RuntimeError as exc:
            raise CosimError(f"finger '{finger}': no static equilibrium under a tip load: {exc}") from None
        _, y = block.function(np.concatenate([qs, np.zeros(2 * n)]), p, ca.DM(block.p0))
        y = np.asarray(y).reshape(-1)
        return y[0:3], y[3:6]

    p0, a0 = pose(np.zeros(3))
    C = np.zeros((3, 3))
    for j in range(3):
        df = np.zeros(3)
        df[j] = COMPLIANCE_PROBE
        C[:, j] = (pose(df)[0] - pose(-df)[0]) / (2 * COMPLIANCE_PROBE)
    return TipState(
        p0=p0, a0=a0 / np.linalg.norm(a0), C=0.5 * (C + C.T), pressure=pressure, tip_mass=tip_mass
    )


@dataclass(frozen=True)
class TipModel:
    """The rest axis a0 and tip compliance C of a finger as polynomials in the tip mass [kg]
    (least squares through :data:`MASS_POINTS` tip states over ``[low, high]`` kg), so the NLP
    sees how a heavier coil sags the finger and turns its tip.  ``fit_error``: the largest
    deviation of the fit at the fitted states, relative to |a0| = 1 and to max|C|."""

    pressure: float
    low: float
    high: float
    a0: np.ndarray  # (3, degree + 1) polynomial coefficients (numpy.polyval order)
    C: np.ndarray  # (3, 3, degree + 1)
    fit_error: float

    def at(self, mass: Any) -> tuple[list[Any], list[list[Any]]]:
        """(a0 (3,) normalised, C (3, 3)) at tip ``mass`` [kg] (backend-neutral)."""
        x = (mass - self.low) / (self.high - self.low)
        a = [_horner(self.a0[c], x) for c in range(3)]
        norm = v.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        return [w / norm for w in a], [[_horner(self.C[i, j], x) for j in range(3)] for i in range(3)]


MASS_POINTS = 7
"""Tip states a :class:`TipModel` is fitted to."""
MASS_DEGREE = 3
"""Degree of the :class:`TipModel` polynomials."""


def tip_model(sc: Scene, finger: str, pressure: float, low: float, high: float) -> TipModel:
    """Fit a :class:`TipModel` of ``finger`` at ``pressure`` [Pa] for tip masses ``low``..``high`` [kg]."""
    masses = np.linspace(low, high, MASS_POINTS)
    states = [tip_state(sc, finger, pressure, m) for m in masses]
    x = (masses - low) / (high - low)
    A = np.array([s.a0 for s in states])  # (n, 3)
    Cs = np.array([s.C for s in states])  # (n, 3, 3)
    ca0 = np.array([np.polyfit(x, A[:, c], MASS_DEGREE) for c in range(3)])
    cC = np.array([[np.polyfit(x, Cs[:, i, j], MASS_DEGREE) for j in range(3)] for i in range(3)])
    err_a = max(float(np.max(np.abs(np.polyval(ca0[c], x) - A[:, c]))) for c in range(3))
    err_c = max(
        float(np.max(np.abs(np.polyval(cC[i, j], x) - Cs[:, i, j]))) for i in range(3) for j in range(3)
    )
    return TipModel(pressure, low, high, ca0, cC, max(err_a, err_c / float(np.max(np.abs(Cs)))))


def _horner(coeffs: np.ndarray, x: Any) -> Any:
    """Σ coeffs[k] x^(deg-k) by Horner's rule (numpy.polyval order; backend-neutral)."""
    out: Any = float(coeffs[0])
    for c in coeffs[1:]:
        out = out * x + float(c)
    return out


def coil_moment(
    current: Any, turns: Any, area: Any, core_remanence: float, core_volume: Any, i_ref: Any
) -> Any:
    """Signed coil moment [A·m²]: :func:`cosim_models.magnetics.electromagnet_moment`."""
    return mag.electromagnet_moment(current, turns, area, core_remanence, core_volume, i_ref)


def magnet_moment(remanence: Any, diameter: Any, height: Any) -> Any:
    """Moment [A·m²] of a cylinder: (B_r/μ0)·π d²/4·h (paper eq. 6)."""
    return remanence / MU0 * math.pi * diameter**2 / 4.0 * height


def pull_along(m_coil: Any, m_target: Any, a_coil: Any, a_target: Any, r: Any, u: Any) -> Any:
    """Component along ``u`` of the dipole force [N] on the coil (moment ``m_coil`` [A·m²] along
    ``a_coil``) from the target (``m_target`` along ``a_target``); ``r`` = target - coil [m]."""
    on_target = mag.dipole_force(v.scale(m_coil, a_coil), v.scale(m_target, a_target), r)
    return -v.dot(on_target, u)


def lambdas(
    a0: Any,
    C: Any,
    offset: np.ndarray,
    target_axis: Any,
    m_coil: Any,
    m_target: Any,
    contact: Any,
    fractions: tuple[float, ...] | np.ndarray = PATH_FRACTIONS,
) -> list[Any]:
    """λ(s_k) = u·C F(s_k) / s_k at s_k = fraction_k · L (module docstring), one per fraction.

    ``a0`` (3,) [1] the coil axis, ``C`` (3, 3) [m/N] the tip compliance (numbers or CasADi
    expressions, nested lists or arrays); ``offset`` (3,) [m] of the target from p0;
    ``target_axis`` (3,) [1]; moments [A·m²]; ``contact`` [m] the contact distance."""
    o = np.asarray(offset, dtype=float)
    dist = float(np.linalg.norm(o))
    u = o / dist
    cu = [sum(C[c][j] * float(u[j]) for j in range(3)) for c in range(3)]  # C u [m/N]; u·C F = (C u)·F
    length = dist - contact
    if any(v.is_symbolic(x) for x in (m_coil, m_target, contact, *cu, *a0, *target_axis)):
        cu_v, a_v, t_v = ca.vertcat(*cu), ca.vertcat(*a0), ca.vertcat(*target_axis)
        out = []
        for frac in fractions:
            s = frac * length
            r = ca.vertcat(*(float(o[c]) - s * float(u[c]) for c in range(3)))
            out.append(pull_along(m_coil, m_target, a_v, t_v, r, cu_v) / s)
        return out
    s_num = np.asarray(fractions, dtype=float) * length  # (K,) [m]
    r_num = o[:, None] - s_num[None, :] * u[:, None]  # (3, K) [m]
    a_n, t_n, c_n = (np.asarray(w, dtype=float) for w in (a0, target_axis, cu))
    return list(pull_along(m_coil, m_target, a_n, t_n, r_num, c_n) / s_num)


def margin(
    state: TipState,
    offset: np.ndarray,
    target_axis: np.ndarray,
    m_coil: float,
    m_target: float,
    contact: float,
) -> float:
    """The capture margin min_s λ(s) - 1 on :data:`DENSE` points of the path (numpy)."""
    if float(np.linalg.norm(offset)) <= contact:
        return math.inf
    fr = np.linspace(1.0 / DENSE, 1.0, DENSE)
    lam = lambdas(state.a0, state.C, offset, target_axis, m_coil, m_target, contact, fr)
    return float(np.min(np.asarray(lam, dtype=float))) - 1.0


def hold_margin(
    state: TipState,
    offset: np.ndarray,
    target_axis: np.ndarray,
    m_hold: float,
    m_target: float,
    contact: float,
) -> float:
    """The hold margin λ(L) - 1 at the end of the path (the tip at contact) with the hold moment
    ``m_hold`` [A·m²]: the pull there moves the tip by more than the path length, so the tip
    stays on the target (the static hold condition of a boost-then-hold schedule; numpy)."""
    if float(np.linalg.norm(offset)) <= contact:
        return math.inf
    lam = lambdas(state.a0, state.C, offset, target_axis, m_hold, m_target, contact, (1.0,))
    return float(np.asarray(lam, dtype=float)[0]) - 1.0


@dataclass(frozen=True)
class Lift:
    """What the lift criterion needs of a scene with a plate below a fixed coil: the magnetic
    part's ``law`` (``dipole`` or ``ucore``), the initial ``gap`` [m] (pole face to magnet top),
    the U-core law's ``gap_area`` [m²] and ``min_gap`` [m], and ``gravity`` [m/s²]."""

    law: str
    gap: float
    gap_area: float
    min_gap: float
    gravity: float


def lift_setup(sc: Scene, coil: str, plate: str) -> Lift:
    """The :class:`Lift` of ``plate`` under ``coil`` in scene ``sc``."""
    mag_part = next(
        p for p in sc.parts.values() if p["type"] == "magnetics" and coil in p.get("elements", [])
    )
    law = str(mag_part["law"])
    if law not in ("dipole", "ucore"):
        raise CosimError(f"{sc.source}: a lift design needs the dipole or ucore law, not '{law}'")
    return Lift(
        law=law,
        gap=float(sc.parts[plate]["gap"]),
        gap_area=float(mag_part.get("gap_area") or 0.0),
        min_gap=float(mag_part.get("min_gap") or 0.0),
        gravity=abs(float(sc.scene["gravity"][2])),
    )


def lift_pull(
    lift: Lift, current: Any, turns: Any, m_coil: Any, m_target: Any, contact: Any, gap: Any = None
) -> Any:
    """Upward pull [N] on the plate's magnet at ``gap`` [m] (default: the initial gap), coaxial
    below the coil (backend-neutral): the dipole law 3 μ0 m1 m2 / (2π d⁴), d = gap + contact
    (the centre distance), or the U-core law μ0 N² i² A_g / (4 (gap + min_gap)²) (paper §III-B;
    the same laws as the plate's lift thresholds, :mod:`cosim.parts.plate`)."""
    g = lift.gap if gap is None else gap
    if lift.law == "ucore":
        return mag.ucore_force(current, turns, lift.gap_area, g + lift.min_gap)
    d = g + contact
    return 3.0 * MU0 * m_coil * m_target / (2.0 * math.pi * d**4)


def lift_lambdas(lift: Lift, masses: tuple[float, ...], pull: Any) -> list[Any]:
    """λ_k = F / (m_k g) per object mass [kg]: the plate rises when λ > 1.  The pull grows as the
    gap closes (both laws), so a plate that rises at the initial gap rises all the way: the lift
    margin min λ - 1 is exact for the quasi-static lift."""
    return [pull / (m * lift.gravity) for m in masses]


def coaxial_capture_moment(m_source: float, spring_force: float, distance: float) -> float:
    """The smallest moment [A·m²] whose coaxial dipole pull by ``m_source`` [A·m²] at
    ``distance`` [m] reaches ``spring_force`` [N]: F = 3 μ0 m1 m2 / (2π d⁴) (closed form)."""
    return 2.0 * math.pi * distance**4 * spring_force / (3.0 * MU0 * m_source)
