"""The design NLP: CasADi + IPOPT on the capture criterion at the sample points of the region,
with the worst case as a smooth (epigraph) constraint; catalogue choices by enumeration (grades,
magnet sizes) and by rounding and re-optimisation (wire gauge, turns).  docs/design.md, "Method".

Decision variables (SI, scaled by their upper bounds): magnet diameter and height, coil turns,
bare wire diameter, core diameter and length, drive current (with a ``boost_hold`` schedule also
the hold current and the boost time), and the worst-case margin ``t``.  The coil's moment follows
the spec's core law (``paper`` or ``soft_iron``, :func:`moment_at`).
Constraints (each normalised as value/limit - 1 <= 0, so their multipliers compare):
λ_jk >= 1 + t at every region point j and path point k (:mod:`cosim.design.criterion`);
t >= the required margin; the periodic peak winding temperature over the duty <= the
insulation class limit (with a schedule: at the end of the boost and of the hold); the supply
voltage the driver needs at that temperature <= the supply; coil mass, outer diameter and length
<= their limits; no thermal runaway; with a schedule, the hold margin at contact and hold
current <= boost current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import T_REF
from cosim_models import vec as v
from cosim_models import winding as wdg

from cosim.config import params as params_mod
from cosim.design import criterion as crit
from cosim.design import driver
from cosim.design.catalogue import Grade
from cosim.design.spec import VARIABLES, Spec
from cosim.errors import CosimError

NAMES = tuple(VARIABLES)
"""The continuous variables of every spec, in the NLP's order (a ``boost_hold`` schedule adds
:data:`cosim.design.spec.SCHEDULE_VARIABLES`: :attr:`Spec.variables`)."""
IPOPT: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 1000,
    "tol": 1e-10,
    "acceptable_tol": 1e-8,
}
MASS_SCALE = 0.05
"""Typical fingertip coil mass [kg]: the scale of the mass objective."""
GROWTH_MAX = 0.99
"""Largest growth a·b of the winding's excess temperature per duty period (1: runaway over cycles)."""
CONSTRAINT_NAMES = {
    "temperature": "winding temperature <= the insulation class limit over the duty",
    "temperature_boost": "winding temperature at the end of the boost <= the insulation class limit",
    "voltage": "supply voltage",
    "voltage_hold": "supply voltage during the hold",
    "hold_order": "hold current <= boost current",
    "mass": "fingertip mass",
    "outer_diameter": "coil outer diameter",
    "length": "coil length",
    "runaway": "thermal runaway over the duty cycle (a hold heats more than its pause cools)",
}


@dataclass(frozen=True)
class Candidate:
    """One design: magnet grade and size, winding, core and drive (SI)."""

    grade: Grade
    magnet_diameter: float
    magnet_height: float
    turns: float
    wire_diameter: float
    wire_overall: float
    core_diameter: float
    core_length: float
    current: float
    stage: str = ""
    status: str = ""
    metrics: dict[str, float] = field(default_factory=dict, compare=False)
    hold_current: float | None = None  # [A] after the boost (boost_hold schedule; None: constant)
    boost_time: float | None = None  # [s] of ``current`` at the start of each hold

    def values(self) -> dict[str, float]:
        out = {n: float(getattr(self, n)) for n in NAMES}
        if self.hold_current is not None and self.boost_time is not None:
            out |= {"hold_current": float(self.hold_current), "boost_time": float(self.boost_time)}
        return out


@dataclass(frozen=True)
class Coil:
    """The coil parameter set's constants the design keeps (SI)."""

    alpha: float
    T_amb: float
    core_remanence: float
    core_saturation: float = 2.0
    core_permeability: float = 4000.0
    core_law: str = "paper"


def coil_constants(spec: Spec) -> Coil:
    part = spec.scene.parts[spec.coil]
    ps = params_mod.load(part["parameters"], "coil", spec.scene.source, f"parts.{spec.coil}.parameters")
    v = ps.values
    return Coil(
        v["alpha"],
        v["T_amb"],
        v["core_remanence"],
        v["core_saturation"],
        v["core_permeability"],
        spec.core_law,
    )


def moment_at(coil: Coil, p: dict[str, Any], turns: Any, current: Any) -> Any:
    """Coil moment [A·m²] at ``current`` [A] under the coil's core law (residual left out)."""
    if coil.core_law == "soft_iron":  # N i S + M_s V tanh(i / i_s): cosim_models.coil.soft_iron_moment
        return turns * current * p["area"] + p["soft_saturation_moment"] * v.tanh(
            current / p["soft_current_scale"]
        )
    return crit.coil_moment(
        current, turns, p["area"], coil.core_remanence, p["core_volume"], p["core_current_scale"]
    )


def _thermal(spec: Spec, coil: Coil, p: dict[str, Any], x: dict[str, Any]) -> None:
    """Peak winding temperature(s) [K], growth per period, supply voltage(s) [V] and the energy of
    one hold [J] of the constant current or of the boost-then-hold schedule, into ``p``."""
    c = spec.constraints
    i = x["current"]
    if "hold_current" not in x:
        p["T_peak"] = wdg.duty_peak_temperature(
            i, p["R20"], coil.alpha, p["C_th"], p["R_th"], coil.T_amb, c["hold"], c["duty"]
        )
        p["growth"] = wdg.duty_growth(i, p["R20"], coil.alpha, p["C_th"], p["R_th"], c["hold"], c["duty"])
        resistance = p["R20"] * (1.0 + coil.alpha * (p["T_peak"] - T_REF))
        p["voltage"] = i * resistance
        p["energy"] = i**2 * resistance * c["hold"]
        return
    ih, tb = x["hold_current"], x["boost_time"] + driver.RAMP_TIME  # the ramp counted at the boost current
    segments = [(i, tb), (ih, c["hold"] - tb)]
    period = None if c["duty"] >= 1.0 else c["hold"] / c["duty"]
    (t_boost, t_hold), p["growth"] = wdg.schedule_temperatures(
        segments, p["R20"], coil.alpha, p["C_th"], p["R_th"], coil.T_amb, period
    )
    r_boost, r_hold = (p["R20"] * (1.0 + coil.alpha * (T - T_REF)) for T in (t_boost, t_hold))
    p["T_boost"], p["T_hold"] = t_boost, t_hold
    p["T_peak"] = v.fmax(t_boost, t_hold)
    p["voltage"] = i * r_boost  # the boost ends at its hottest; the hold current is no larger
    p["voltage_hold"] = ih * r_hold  # the hold's hotter end is the boost's: covered by the boost row
    p["energy"] = i**2 * r_boost * tb + ih**2 * r_hold * (c["hold"] - tb)


def properties(spec: Spec, coil: Coil, x: dict[str, Any], grade: Grade, overall: Any) -> dict[str, Any]:
    """Every derived quantity of the design ``x`` (backend-neutral): the winding's
    (:func:`cosim_models.winding.coil_properties`), the moments [A·m²] (the coil's at the drive
    current, and with a schedule ``m_hold`` at the hold current), the contact distance [m], the
    peak winding temperature [K], the supply voltage [V] and the energy of one hold [J]."""
    p = wdg.coil_properties(x["turns"], x["wire_diameter"], overall, x["core_diameter"], x["core_length"])
    if coil.core_law == "soft_iron":
        p["soft_saturation_moment"], p["soft_current_scale"] = wdg.soft_iron_core(
            x["turns"],
            x["core_diameter"],
            p["outer_diameter"],
            x["core_length"],
            p["core_volume"],
            coil.core_saturation,
            coil.core_permeability,
        )
    p["m_coil"] = moment_at(coil, p, x["turns"], x["current"])
    if "hold_current" in x:
        p["m_hold"] = moment_at(coil, p, x["turns"], x["hold_current"])
    p["m_target"] = crit.magnet_moment(grade.remanence_min, x["magnet_diameter"], x["magnet_height"])
    p["contact"] = 0.5 * x["core_length"] + 0.5 * x["magnet_height"]
    _thermal(spec, coil, p, x)
    p["magnet_mass"] = grade.density * math.pi * x["magnet_diameter"] ** 2 / 4 * x["magnet_height"]
    return p


def limits(spec: Spec, p: dict[str, Any], x: dict[str, Any]) -> dict[str, Any]:
    """The normalised constraints value/limit - 1 (<= 0 holds)."""
    c = spec.constraints
    out = {
        "temperature": (p["T_peak"] - c_temperature(spec)) / c_temperature(spec),
        "voltage": p["voltage"] / c["supply_voltage"] - 1.0,
        "mass": p["mass"] / c["fingertip_mass"] - 1.0,
        "outer_diameter": p["outer_diameter"] / c["outer_diameter"] - 1.0,
        "length": x["core_length"] / c["length"] - 1.0,
        "runaway": p["growth"] / GROWTH_MAX - 1.0,
    }
    if "hold_current" in x:  # smooth rows: each end of a segment, each segment's voltage
        out["temperature"] = (p["T_hold"] - c_temperature(spec)) / c_temperature(spec)
        out["temperature_boost"] = (p["T_boost"] - c_temperature(spec)) / c_temperature(spec)
        out["voltage_hold"] = p["voltage_hold"] / c["supply_voltage"] - 1.0
        out["hold_order"] = x["hold_current"] / x["current"] - 1.0
    return out


def c_temperature(spec: Spec) -> float:
    return spec.temperature_limit


def target_axis(spec: Spec, a0: Any) -> Any:
    """The target's axis [1]: the scene's, or (not given) the coil's initial axis ``a0``."""
    axis = spec.scene.parts[spec.magnet].get("axis")
    return a0 if axis is None else np.asarray(axis, dtype=float) / np.linalg.norm(axis)


def tip_states(spec: Spec, tip_mass: float) -> list[crit.TipState]:
    return [crit.tip_state(spec.scene, spec.finger, p, tip_mass) for p in spec.pressures]


MASS_FLOOR = 2e-3
"""Lightest coil [kg] the tip models cover (below any real winding on a core)."""


def tip_models(spec: Spec) -> list[crit.TipModel]:
    """One :class:`~cosim.design.criterion.TipModel` per pressure, over the coil masses the spec allows."""
    high = spec.constraints["fingertip_mass"] * 1.05
    return [crit.tip_model(spec.scene, spec.finger, p, MASS_FLOOR, high) for p in spec.pressures]


def point_margins(
    spec: Spec, states: list[crit.TipState], offsets: np.ndarray, p: dict[str, Any], part: str = "both"
) -> np.ndarray:
    """(n_pressures, n_offsets) margins (dense numpy): the capture margin
    (:func:`cosim.design.criterion.margin`) and, with a schedule, the smaller of it and the hold
    margin at the hold current (:func:`cosim.design.criterion.hold_margin`) above its requirement
    ``constraints.hold_margin``; ``part`` = ``"capture"`` or ``"hold"`` gives one of them alone
    (the hold margin itself)."""
    if part == "hold" or (part == "both" and "m_hold" in p):
        hold = np.array(
            [
                [
                    crit.hold_margin(
                        s,
                        o,
                        target_axis(spec, s.a0),
                        float(p.get("m_hold", p["m_coil"])),
                        float(p["m_target"]),
                        float(p["contact"]),
                    )
                    for o in offsets
                ]
                for s in states
            ]
        )
        if part == "hold":
            return hold
        above = hold - spec.constraints["hold_margin"]
        return np.minimum(above, point_margins(spec, states, offsets, p, "capture"))
    return np.array(
        [
            [
                crit.margin(
                    s,
                    o,
                    target_axis(spec, s.a0),
                    float(p["m_coil"]),
                    float(p["m_target"]),
                    float(p["contact"]),
                )
                for o in offsets
            ]
            for s in states
        ]
    )


def lift_lambdas(spec: Spec, p: dict[str, Any], x: dict[str, Any]) -> list[Any]:
    """λ_k of a lift design at every object mass of the region (:func:`cosim.design.criterion.lift_lambdas`)."""
    lift = crit.lift_setup(spec.scene, spec.coil, spec.plate)
    pull = crit.lift_pull(lift, x["current"], x["turns"], p["m_coil"], p["m_target"], p["contact"])
    return crit.lift_lambdas(lift, spec.masses, pull)


def evaluate(spec: Spec, coil: Coil, cand: Candidate) -> Candidate:
    """``cand`` with its metrics: every derived property, the worst-case margin over the region's
    sample points at the design's own fingertip mass, and which limits it violates."""
    p = properties(spec, coil, cand.values(), cand.grade, cand.wire_overall)
    states = tip_states(spec, float(p["mass"])) if spec.kind == "capture" else []
    lim = limits(spec, p, cand.values())
    keep = (
        "R20",
        "L",
        "mass",
        "C_th",
        "R_th",
        "outer_diameter",
        "wire_length",
        "T_peak",
        "voltage",
        "energy",
    )
    metrics = {k: float(p[k]) for k in keep}
    metrics |= {
        "m_coil": float(p["m_coil"]),
        "m_target": float(p["m_target"]),
        "contact": float(p["contact"]),
    }
    metrics["magnet_mass"] = float(p["magnet_mass"])
    if spec.kind == "lift":
        metrics["margin"] = float(np.min(lift_lambdas(spec, p, cand.values()))) - 1.0
    else:
        metrics["margin"] = float(np.min(point_margins(spec, states, spec.offsets, p, "capture")))
    held = True
    if "m_hold" in p:
        metrics["m_hold"] = float(p["m_hold"])
        metrics["hold_margin"] = float(np.min(point_margins(spec, states, spec.offsets, p, "hold")))
        held = metrics["hold_margin"] >= spec.constraints["hold_margin"] - 1e-6
    metrics["feasible"] = float(
        all(float(g) <= 1e-6 for g in lim.values())
        and metrics["margin"] >= spec.constraints["margin"] - 1e-6
        and held
    )
    return replace(cand, metrics=metrics)


@dataclass
class Problem:
    """What one NLP solve is asked: the magnet, fixed variables, objective and caps."""

    grade: Grade
    fixed: dict[str, float] = field(default_factory=dict)
    overall: float | None = None  # fixed wire overall diameter [m] (catalogue gauge)
    objective: str = "margin"
    caps: dict[str, float] = field(default_factory=dict)  # objective name -> cap (margin: floor)
    floor: bool = True  # impose the spec's required margin
    floor_extra: float = 0.0  # raise the margin floor (and a margin cap) by this much (dense-check shortfall)
    start: dict[str, float] | None = None


@dataclass
class Solved:
    candidate: Candidate | None
    status: str
    binding: str
    violation: str = ""
    duals: dict[str, float] = field(default_factory=dict)


HOLD_RESERVE = 0.01
"""Hold margin the NLP keeps above the requirement: it covers the tip model's fit error (about
1e-3, :class:`~cosim.design.criterion.TipModel`), by which the exact hold margin at the design's
own mass may differ from the NLP's."""
NO_CAP = 1e9
"""A cap that never binds (the NLP keeps one cap row per objective; parameters switch them)."""


@dataclass
class Nlp:
    """The design NLP of one spec and objective, built once (CasADi SX, IPOPT); parameters
    ``P = [B_r, density, overall, use_fit, cap_margin, cap_mass, cap_energy]`` switch the magnet
    grade, a fixed wire gauge (``use_fit`` 0) and the caps, so every catalogue combination and
    every point of a Pareto front reuses it."""

    solver: Any
    n_limits: int
    n_lambda: int
    limit_names: tuple[str, ...]
    overall: Any  # Function (x, P) -> overall wire diameter [m]


_NLPS: dict[tuple[Any, ...], Nlp] = {}


def _nlp_key(spec: Spec, objective: str) -> tuple[Any, ...]:
    """Everything the NLP's expressions depend on."""
    return (
        spec.source,
        spec.text,
        spec.offsets.tobytes(),
        spec.pressures,
        spec.masses,
        spec.core_law,
        tuple(sorted(spec.bounds.items())),
        tuple(sorted((k, str(v)) for k, v in spec.constraints.items())),
        objective,
    )


def build_nlp(spec: Spec, coil: Coil, objective: str) -> Nlp:
    key = _nlp_key(spec, objective)
    if key in _NLPS:
        return _NLPS[key]
    names = spec.variables
    xn = ca.SX.sym("x", len(names))
    t = ca.SX.sym("t")
    P = ca.SX.sym("P", 7)
    scale = np.array([spec.bounds[n][1] for n in names])
    x = {n: xn[k] * scale[k] for k, n in enumerate(names)}
    overall = P[3] * spec.catalogues.overall_diameter(x["wire_diameter"]) + (1 - P[3]) * P[2]
    grade = Grade("parameter", P[0], P[0], P[1], "")  # type: ignore[arg-type]
    p = properties(spec, coil, x, grade, overall)
    lim = limits(spec, p, x)
    lam: list[Any] = []
    hold: list[Any] = []  # rows >= 0: the hold margin at its requirement
    if spec.kind == "lift":
        lam = lift_lambdas(spec, p, x)
    for model in tip_models(spec) if spec.kind == "capture" else []:
        a0, C = model.at(p["mass"])
        axis = target_axis(spec, a0)
        for o in spec.offsets:
            lam.extend(crit.lambdas(a0, C, o, axis, p["m_coil"], p["m_target"], p["contact"]))
            if "m_hold" in p:  # the hold current keeps the tip at contact (criterion.hold_margin)
                held = crit.lambdas(a0, C, o, axis, p["m_hold"], p["m_target"], p["contact"], (1.0,))
                hold.extend(h - 1.0 - spec.constraints["hold_margin"] - HOLD_RESERVE for h in held)
    caps = [t - P[4], P[5] - _objective_value("mass", p, t), P[6] - _objective_value("energy", p, t)]
    g = ca.vertcat(*lim.values(), *(lm - 1.0 - t for lm in lam), *hold, *caps)
    nlp = {"x": ca.vertcat(xn, t), "p": P, "f": _objective_value(objective, p, t, minimise=True), "g": g}
    solver = ca.nlpsol("design", "ipopt", nlp, _solver_options())
    out = Nlp(solver, len(lim), len(lam) + len(hold), tuple(lim), ca.Function("overall", [xn, P], [overall]))
    _NLPS[key] = out
    return out


def solve(spec: Spec, coil: Coil, prob: Problem) -> Solved:
    """One IPOPT solve of the design NLP (module docstring)."""
    nlp = build_nlp(spec, coil, prob.objective)
    names = spec.variables
    scale = np.array([spec.bounds[n][1] for n in names])
    lbx, ubx = [], []
    for n in names:
        lo, hi = (prob.fixed[n], prob.fixed[n]) if n in prob.fixed else spec.bounds[n]
        lbx.append(lo / spec.bounds[n][1])
        ubx.append(hi / spec.bounds[n][1])
    lbx.append(spec.constraints["margin"] + prob.floor_extra if prob.floor else -math.inf)
    ubx.append(math.inf)
    caps = [
        prob.caps.get("margin", -NO_CAP) + prob.floor_extra,
        prob.caps.get("mass", NO_CAP * MASS_SCALE) / MASS_SCALE,
    ]
    caps.append(prob.caps.get("energy", NO_CAP))
    use_fit = prob.overall is None
    P = [
        prob.grade.remanence_min,
        prob.grade.density,
        0.0 if use_fit else prob.overall,
        float(use_fit),
        *caps,
    ]
    n_g = nlp.n_limits + nlp.n_lambda + 3
    lbg = [-math.inf] * nlp.n_limits + [0.0] * (nlp.n_lambda + 3)
    ubg = [0.0] * nlp.n_limits + [math.inf] * (nlp.n_lambda + 3)
    assert len(lbg) == n_g
    start = prob.start or {n: math.sqrt(spec.bounds[n][0] * spec.bounds[n][1]) for n in names}
    x0 = [prob.fixed.get(n, start[n]) / spec.bounds[n][1] for n in names] + [0.0]
    res = nlp.solver(x0=x0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = nlp.solver.stats()
    status = "ok" if stats["success"] else str(stats.get("return_status", "failed"))
    xs = np.asarray(res["x"]).reshape(-1)[:-1]
    xv = xs * scale
    gv = np.asarray(res["g"]).reshape(-1)
    g_now = {name: float(gv[k]) for k, name in enumerate(nlp.limit_names)}
    violated = max(g_now, key=lambda k: g_now[k])
    x_of = dict(zip(names, (float(x) for x in xv), strict=True))
    cand = Candidate(
        grade=prob.grade,
        magnet_diameter=x_of["magnet_diameter"],
        magnet_height=x_of["magnet_height"],
        turns=x_of["turns"],
        wire_diameter=x_of["wire_diameter"],
        wire_overall=float(nlp.overall(xs, P)),
        core_diameter=x_of["core_diameter"],
        core_length=x_of["core_length"],
        current=x_of["current"],
        status=status,
        hold_current=x_of.get("hold_current"),
        boost_time=x_of.get("boost_time"),
    )
    duals = {name: abs(float(res["lam_g"][k])) for k, name in enumerate(nlp.limit_names)}
    lam_x = np.abs(np.asarray(res["lam_x"]).reshape(-1)[:-1] * xs)  # per relative change of the bound
    binding = _binding(spec, g_now, xv, prob, duals, lam_x)
    if status != "ok":
        return Solved(None, status, binding, violation=violated)
    return Solved(cand, status, binding)


def _binding(
    spec: Spec,
    g_now: dict[str, float],
    xv: np.ndarray,
    prob: Problem,
    duals: dict[str, float],
    lam_x: np.ndarray,
) -> str:
    """The active constraints and bounds at the solution, the most binding first: ordered by their
    multipliers (the objective's sensitivity to a relative relaxation of each limit)."""
    active = [(duals[n], CONSTRAINT_NAMES[n]) for n, g in g_now.items() if g > -1e-5]
    for k, n in enumerate(spec.variables):
        lo, hi = spec.bounds[n]
        if n in prob.fixed or lo == hi:
            continue
        if xv[k] >= hi * (1 - 1e-5):
            active.append((float(lam_x[k]), f"variables.{n} <= max"))
        elif xv[k] <= lo * (1 + 1e-5):
            active.append((float(lam_x[k]), f"variables.{n} >= min"))
    names = [name for _, name in sorted(active, key=lambda a: -a[0])]
    if not names:
        return ""
    return names[0] + (f" (also active: {', '.join(names[1:])})" if len(names) > 1 else "")


def _solver_options() -> dict[str, Any]:
    """nlpsol options: IPOPT quiet, with :data:`IPOPT`."""
    return {"print_time": False, "ipopt": dict(IPOPT)}


TIE_BREAK = 1e-4
"""Weight of the energy (per :data:`ENERGY_SCALE`) added to a mass or margin objective of a
``boost_hold`` schedule: neither objective depends on the boost time or the hold current while
their constraints hold, and of those designs the one of least energy is taken."""
ENERGY_SCALE = 100.0
"""Typical Joule energy of one hold [J]: the scale of :data:`TIE_BREAK`."""


def _objective_value(name: str, p: dict[str, Any], t: Any, minimise: bool = False) -> Any:
    tie = TIE_BREAK * p["energy"] / ENERGY_SCALE if minimise and "m_hold" in p and name != "energy" else 0.0
    if name == "margin":
        return -t + tie if minimise else t
    if name == "mass":
        return p["mass"] / MASS_SCALE + tie
    return p["energy"]


def raise_infeasible(spec: Spec, best: Solved | None, best_margin: float) -> None:
    """The one-line error of a spec no design within the bounds can meet."""
    need = spec.constraints["margin"]
    if best is None or best.candidate is None:
        what = CONSTRAINT_NAMES.get(best.violation, best.violation) if best else "no solve"
        raise CosimError(
            f"{spec.source}: design infeasible: no design within the bounds meets the constraints "
            f"(most violated: {what})"
        )
    raise CosimError(
        f"{spec.source}: design infeasible: the largest worst-case {spec.kind} margin over the region within "
        f"the bounds is {best_margin:.3g} (required >= {need:g}); binding: {best.binding or 'none'}"
    )


def smallest_moment(m_source: float, spring_force: float, distance: float, upper: float = 100.0) -> float:
    """The smallest moment [A·m²] whose coaxial pull by ``m_source`` [A·m²] at ``distance`` [m]
    reaches ``spring_force`` [N], by IPOPT on the criterion's own force expression
    (:func:`cosim.design.criterion.pull_along`): the closed-form check of the NLP machinery
    (compare :func:`cosim.design.criterion.coaxial_capture_moment`).  ``upper``: the moment's bound."""
    m = ca.SX.sym("m")
    axis = np.array([0.0, 0.0, 1.0])
    r = ca.vertcat(0.0, 0.0, distance)  # target on the coil's axis
    pull = crit.pull_along(m_source, m, axis, axis, r, axis)
    nlp = {"x": m, "f": m, "g": pull / spring_force - 1.0}
    solver = ca.nlpsol("moment", "ipopt", nlp, _solver_options())
    res = solver(x0=upper / 2, lbx=0.0, ubx=upper, lbg=0.0, ubg=math.inf)
    if not solver.stats()["success"]:
        raise CosimError(f"no moment up to {upper:g} A.m2 reaches {spring_force:g} N at {distance:g} m")
    return float(res["x"])
