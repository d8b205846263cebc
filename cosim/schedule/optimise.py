"""Optimal-control current scheduling under thermal limits (docs/physics.md, "Thermal limits"; docs/scheduling.md).

The problem is built from the scene's assembly (:func:`cosim.schedule.model.flatten`):
the same CasADi block functions the FMUs are exported from, wired by the
scene's connections.  Decision: the coil voltage, piecewise constant on the
stated grid; states: everything the assembly integrates (finger angles and
rates, coil current and winding temperature).  Direct collocation (Radau,
degree ``collocation_degree``, one element per control interval) in CasADi's
``Opti``, solved by IPOPT (:mod:`cosim.schedule.nlp`).

Problems (``[schedule] problem``):

* ``soft_landing``: reach the target (gap 0) at ``horizon`` with an approach
  speed at most ``approach_speed_max`` and a holding force at least
  ``holding_force``, gap >= 0 before;
* ``long_hold``: hold the target at the contact distance for ``horizon`` with
  the holding force >= ``holding_force`` from ``ramp`` on;

both minimise the Joule energy ∫ R(T) i² dt subject to |V| <= ``voltage_max``,
|i| <= ``current_max`` and T <= ``temperature_max`` - ``temperature_margin``.

Before solving, :func:`check_feasibility` rejects requests that cannot be met
(a limit below ambient, a holding force beyond the largest current, a hold
that overheats even at the least current, an unreachable target), naming the
constraint.  The prediction stored with the schedule is the monolithic model
integrated by CVODES under the optimal (piecewise-constant) voltage; where it
misses a constraint by the collocation error the NLP is tightened by the miss
and solved again (:func:`optimise`).  The baseline is the paper's constant current held by
an ideal current driver: V(t) = R(T(t)) i_b with the current starting at i_b,
so L di/dt = 0 exactly.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import vec as v
from cosim_models.magnetics import dipole_force
from scipy.optimize import brentq

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.core.events import first_crossing
from cosim.errors import CosimError, InputError
from cosim.schedule.model import FlatModel, compile_model, finalize, flatten
from cosim.schedule.nlp import ScheduleInfeasible, Solution, solve
from cosim.units.magnetics import Element, Law, build_function

Z_COMMON = ("current", "temperature", "power", "resistance", "holding_force")
Z_LANDING = ("gap", "gap_rate")


@dataclass
class Ocp:
    """Everything the optimal-control problem needs, from one scene."""

    scene: scene_mod.Scene
    settings: dict[str, Any]
    assembly: Any
    model: FlatModel
    f: ca.Function  # (x, V, P) -> (xdot, z), compiled
    f_nlp: ca.Function  # the same without the contact law (the NLP's model)
    z_names: tuple[str, ...]
    grid: np.ndarray  # node times [s]
    coil: dict[str, float]  # the coil's parameter values (SI)
    hold_distance: float  # [m] centre distance at contact
    target_moment: float  # [A.m2]
    moment_law: ca.Function  # i -> coil moment [A.m2] (the coil block's own output)
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def problem(self) -> str:
        return str(self.settings["problem"])

    def z(self, name: str) -> int:
        return self.z_names.index(name)

    @property
    def temperature_bound(self) -> float:
        return float(self.settings["temperature_max"] - self.settings["temperature_margin"])

    @property
    def current_cap(self) -> float:
        """Largest steady current [A]: ``min(current_max, voltage_max / R(T_amb))``."""
        c = self.coil
        r_amb = c["R20"] * (1 + c["alpha"] * (c["T_amb"] - 293.15))
        return float(min(self.settings["current_max"], self.settings["voltage_max"] / r_amb))

    def coaxial_force(self, current: float) -> float:
        """Attraction [N] of the coil at ``current`` and the target, coaxial at the contact distance:
        the largest force any orientation gives (dipole law, magnetics.dipole_force)."""
        m = float(self.moment_law(current))
        return _coaxial_force(m, self.target_moment, self.hold_distance)


def _coaxial_force(m_coil: Any, m_target: Any, distance: float) -> Any:
    f = dipole_force(v.stack(0.0, 0.0, m_coil), v.stack(0.0, 0.0, m_target), v.stack(0.0, 0.0, distance))
    return -f[2]  # force on the target points back at the coil: attraction is positive


def _magnetics_of(scene: scene_mod.Scene, a: str, b: str) -> tuple[str, str]:
    for name, part in scene.parts.items():
        if part["type"] == "magnetics" and a in part["elements"] and b in part["elements"]:
            el = part["elements"]
            first, second = (a, b) if el.index(a) < el.index(b) else (b, a)
            return name, f"gap_{first}_{second}"
    raise ScheduleInfeasible(
        "schedule.target", f"no magnetics part couples '{a}' and '{b}' (a soft landing needs their gap)"
    )


def _contactless(sc: scene_mod.Scene, assembly: Any, mag: str) -> ca.Function:
    """The scene's magnetic function (as :mod:`cosim.assembly.builder` builds it) without the contact law."""
    part = sc.parts[mag]
    elements = []
    for e in part["elements"]:
        vals = assembly.parameter_sets[e].values
        elements.append(
            Element(e, vals["contact_radius"], vals["turns"] if sc.parts[e]["type"] == "coil" else 0.0)
        )
    defaults = Law()
    law = Law(part["law"], part.get("gap_area", defaults.gap_area), part.get("min_gap", defaults.min_gap))
    return build_function(elements, 0.0, 0.0, law)[0]


def _coupling(sc: scene_mod.Scene, a: str, b: str) -> tuple[str, str] | None:
    try:
        return _magnetics_of(sc, a, b)
    except ScheduleInfeasible:
        return None


def _model_function(
    sc: scene_mod.Scene, assembly: Any, contact: bool
) -> tuple[ca.Function, tuple[str, ...], FlatModel]:
    """``(x, V, P) -> (xdot, z)`` of the assembly; ``contact=False``: without the contact law."""
    s = sc.schedule
    assert s is not None
    coil, target = s["coil"], s["target"]
    coupling = _coupling(sc, coil, target)
    functions = {}
    if coupling is not None and not contact:
        functions[coupling[0]] = _contactless(sc, assembly, coupling[0])
    model = flatten(assembly, (coil, "voltage"), functions)
    z = {name: model.port(coil, name) for name in ("current", "temperature", "power", "resistance")}
    names: tuple[str, ...] = Z_COMMON
    if coupling is not None:
        mag, gap_port = coupling
        res = model._resolver
        pa, pb = res.input(mag, f"{coil}_position"), res.input(mag, f"{target}_position")
        va, vb = res.input(mag, f"{coil}_velocity"), res.input(mag, f"{target}_velocity")
        r = pb - pa
        rn = ca.norm_2(r)
        z["holding_force"] = ca.dot(model.port(mag, f"{coil}_magnetic_force"), r) / rn
        z["gap"] = model.port(mag, gap_port)
        z["gap_rate"] = ca.dot(r, vb - va) / rn
        names = Z_COMMON + Z_LANDING
    elif s["problem"] == "long_hold" and sc.parts[target]["type"] == "permanent_magnet":
        # no magnetic block couples them (a coil without a pose): the dipole law, coaxial at contact
        d = assembly.parameter_sets[coil].values["contact_radius"]
        d += assembly.parameter_sets[target].values["contact_radius"]
        z["holding_force"] = _coaxial_force(model.port(coil, "moment"), model.port(target, "moment"), d)
    else:
        raise CosimError(f"{sc.source}: schedule.target: no magnetics part couples '{coil}' and '{target}'")
    finalize(model)
    suffix = "" if contact else "_contactless"
    fn = ca.Function(
        f"schedule_{s['problem']}{suffix}",
        [model.x, model.V, model.P],
        [model.xdot, ca.vertcat(*[z[n] for n in names])],
        ["x", "V", "P"],
        ["xdot", "z"],
    )
    return fn, names, model


def _node_grid(sc: scene_mod.Scene) -> np.ndarray:
    """The decision grid: ``intervals`` equal intervals after the ramp (one ramp interval first).

    Its nodes must be communication points of the scene's macro step, or the schedule could not be
    replayed (``cosim run --schedule``): checked here, before the expensive solve."""
    s = sc.schedule
    assert s is not None
    n, T, ramp = int(s["intervals"]), float(s["horizon"]), float(s["ramp"])
    if ramp > 0:
        grid = np.unique(np.concatenate([[0.0], ramp + (T - ramp) * np.arange(n) / n, [T]]))
    else:
        grid = T * np.arange(n + 1) / n
    h = float(sc.master["step"]) if sc.master else 0.0
    k = grid / h if h > 0 else np.zeros(1)
    if np.any(np.abs(k - np.round(k)) > 1e-6):
        steps = round((T - ramp) / h)
        fits = [
            m
            for m in range(max(1, n - 20), n + 21)
            if steps % m == 0 and abs(ramp / h - round(ramp / h)) < 1e-6
        ]
        hint = f"; e.g. intervals = {min(fits, key=lambda m: abs(m - n))}" if fits else ""
        raise InputError(
            sc.source,
            "schedule.intervals",
            f"nodes every {(T - ramp) / n:.6g} s that fall on the macro step {h:g} s "
            f"(the replay steps the schedule with it){hint}",
        )
    return grid


def prepare(sc: scene_mod.Scene) -> Ocp:
    """Assemble the scene and build the compiled models of the problem (with the contact law,
    to simulate; without it, for the NLP: gap >= 0 is a constraint up to the arrival, so the
    contact is never active there, and the arrival at gap = 0 must not sit on the law's kink,
    which finite differences would smear into a spurious stiffness)."""
    if sc.schedule is None:
        raise CosimError(f"{sc.source}: scene has no [schedule] table (see docs/scheduling.md)")
    s = sc.schedule
    assembly = builder.assemble(sc)
    coil, target = s["coil"], s["target"]
    if coil not in assembly.blocks:
        raise CosimError(f"{sc.source}: schedule.coil: '{coil}' is not an FMU part")
    if s["problem"] == "soft_landing" and _coupling(sc, coil, target) is None:
        raise CosimError(f"{sc.source}: schedule.target: no magnetics part couples '{coil}' and '{target}'")
    grid = _node_grid(sc)
    t0 = _time.perf_counter()
    fn, names, model = _model_function(sc, assembly, contact=True)
    f = compile_model(fn.name(), fn)
    if _coupling(sc, coil, target) is not None:
        fn_nlp, _, _ = _model_function(sc, assembly, contact=False)
        f_nlp = compile_model(fn_nlp.name(), fn_nlp, exact=True)
    else:
        f_nlp = f
    # the NLP uses IPOPT's exact Hessian where the model carries exact second derivatives
    info: dict[str, Any] = {"compile_time": _time.perf_counter() - t0, "exact_hessian": f_nlp is not f}
    coil_vals = dict(assembly.parameter_sets[coil].values)
    hold_distance = float(
        coil_vals["contact_radius"] + assembly.parameter_sets[target].values["contact_radius"]
    )
    target_moment = float(assembly.initial.get(target, {}).get("moment", [0.0])[0])
    blk = assembly.blocks[coil]
    i = ca.MX.sym("i")
    y = blk.function(ca.vertcat(i, *blk.x0[1:]), 0.0, ca.DM(blk.p0))[1]  # the moment depends on i only
    moment = ca.Function("moment", [i], [y[blk.names("outputs").index("moment")]])
    return Ocp(
        sc, s, assembly, model, f, f_nlp, names, grid, coil_vals, hold_distance, target_moment, moment, info
    )


# ---------------------------------------------------------------------------------------------- simulation


@dataclass
class Trajectory:
    """A simulated trajectory on ``time``: states ``x`` (nx, nt), outputs ``z`` (nz, nt), voltage."""

    time: np.ndarray
    x: np.ndarray
    z: np.ndarray
    voltage: np.ndarray
    energy: np.ndarray  # cumulative ∫ R i² dt [J]


def _integrator(ocp: Ocp, tout: np.ndarray) -> ca.Function:
    """CVODES from 0 with outputs at ``tout``; parameters ``(V, i_b, w)``: the applied voltage
    is ``(1 - w) V + w R(T) i_b`` (``w = 1``: ideal current driver holding ``i_b``)."""
    key = tuple(np.round(tout, 12))
    cache = ocp.info.setdefault("_integrators", {})
    if key in cache:
        return cache[key]
    x = ca.MX.sym("x", ocp.model.x.shape[0])
    p = ca.MX.sym("p", 3)
    P = ca.DM(ocp.model.P0)
    _, z0 = ocp.f(x, 0.0, P)
    xdot, zz = ocp.f(x, (1 - p[2]) * p[0] + p[2] * p[1] * z0[ocp.z("resistance")], P)
    dae = {"x": x, "p": p, "ode": xdot, "quad": zz[ocp.z("power")]}
    opts = {"abstol": 1e-10, "reltol": 1e-8, "max_num_steps": 500000}
    cache[key] = ca.integrator("sim", "cvodes", dae, 0.0, list(tout), opts)
    return cache[key]


def simulate(
    ocp: Ocp,
    grid: np.ndarray,
    voltages: np.ndarray | None,
    samples: int,
    hold_current: float | None = None,
) -> Trajectory:
    """Integrate the model over ``grid`` with piecewise-constant ``voltages`` (or, with
    ``hold_current``, the ideal current driver), ``samples`` outputs per interval.

    Runs of equal voltage are integrated in one go (a restart of CVODE costs a Jacobian)."""
    x = ocp.model.x0.copy()
    ic = ocp.model.state_names.index(f"{ocp.settings['coil']}.i")
    if hold_current is not None:
        x[ic] = hold_current
    n = len(grid) - 1
    volts = np.zeros(n) if voltages is None else np.asarray(voltages, dtype=float)
    ts, xs, es = [float(grid[0])], [x.copy()], [0.0]
    k = 0
    while k < n:
        m = k + 1
        while m < n and (hold_current is not None or volts[m] == volts[k]):
            m += 1
        tout = np.concatenate(
            [grid[j] + (grid[j + 1] - grid[j]) * np.arange(1, samples + 1) / samples for j in range(k, m)]
        )
        p = [float(volts[k]), 0.0, 0.0] if hold_current is None else [0.0, hold_current, 1.0]
        try:
            r = _integrator(ocp, tout - grid[k])(x0=x, p=p)
        except RuntimeError as exc:
            raise CosimError(
                f"schedule: simulation failed in [{grid[k]:.6g}, {grid[m]:.6g}] s: {str(exc).splitlines()[-1]}"
            ) from None
        X = r["xf"].full()
        ts += list(tout)
        xs += list(X.T)
        es += list(es[-1] + r["qf"].full().reshape(-1))
        x = X[:, -1].copy()
        k = m
    time = np.array(ts)
    X = np.array(xs).T
    z = ocp.f.map(X.shape[1])(X, 0.0, ca.repmat(ca.DM(ocp.model.P0), 1, X.shape[1]))[1].full()
    if hold_current is not None:
        V = hold_current * z[ocp.z("resistance")]
    else:  # right-continuous samples of the schedule; the last sample keeps the last value
        V = np.append(np.repeat(volts, samples), volts[-1])
    return Trajectory(time, X, z, V, np.array(es))


# ---------------------------------------------------------------------------------------------- baselines


def _required_current(ocp: Ocp) -> float:
    """Least current [A] whose coaxial holding force reaches ``holding_force`` (moment law is monotone)."""
    need = float(ocp.settings["holding_force"])
    if need <= 0:
        return 0.0
    return float(brentq(lambda i: ocp.coaxial_force(i) - need, 0.0, ocp.current_cap, xtol=1e-12, rtol=1e-12))


def check_feasibility(ocp: Ocp, samples: int) -> dict[str, Any]:
    """Infeasible requests found before solving (each raises :class:`ScheduleInfeasible`)."""
    s, c = ocp.settings, ocp.coil
    bound = ocp.temperature_bound
    if bound <= c["T_amb"]:
        raise ScheduleInfeasible(
            "temperature_max",
            f"temperature_max - temperature_margin = {bound - 273.15:.4g} degC is not above the ambient "
            f"temperature {c['T_amb'] - 273.15:.4g} degC of coil '{s['coil']}': the coil starts beyond it",
        )
    cap = ocp.current_cap
    need = float(s["holding_force"])
    f_cap = ocp.coaxial_force(cap)
    if need > f_cap:
        raise ScheduleInfeasible(
            "holding_force",
            f"{need:.4g} N exceeds the largest force any current can give: {f_cap:.4g} N at "
            f"{cap:.4g} A = min(current_max, voltage_max / R(T_amb)), coaxial at the contact distance "
            f"{ocp.hold_distance * 1e3:.4g} mm",
        )
    info: dict[str, Any] = {"current_cap": cap, "force_cap": f_cap}
    if ocp.problem == "long_hold":
        if need > 0 and s["ramp"] <= 0:
            raise ScheduleInfeasible(
                "holding_force",
                "required from t = 0, but the coil starts de-energised: set schedule.ramp > 0",
            )
        i_req = _required_current(ocp)
        info["required_current"] = i_req
        if i_req > 0:
            # the coolest admissible history: no current in the ramp, then the least current held
            traj = simulate(ocp, ocp.grid[1:] - ocp.grid[1], None, samples, hold_current=i_req)
            t_hot = first_crossing(traj.time, traj.z[ocp.z("temperature")], bound, "up")
            if math.isfinite(t_hot):
                raise ScheduleInfeasible(
                    "temperature_max",
                    f"the holding force {need:.4g} N needs at least {i_req:.4g} A, which heats coil "
                    f"'{s['coil']}' past {bound - 273.15:.4g} degC at t = {t_hot + ocp.grid[1]:.4g} s "
                    f"(hold time {s['horizon']:.4g} s)",
                )
            v_need = float(np.max(traj.voltage))
            if v_need > s["voltage_max"]:
                raise ScheduleInfeasible(
                    "voltage_max",
                    f"holding {i_req:.4g} A needs {v_need:.4g} V as the winding warms, above {s['voltage_max']:.4g} V",
                )
    else:
        tf = float(s["horizon"])
        grid = np.array([0.0, tf])
        traj = simulate(ocp, grid, None, max(samples * (len(ocp.grid) - 1), 50), hold_current=cap)
        gap = traj.z[ocp.z("gap")]
        if gap[0] <= 0:
            raise ScheduleInfeasible("schedule.target", "the coil starts in contact with the target")
        if np.min(gap) > 0:
            raise ScheduleInfeasible(
                "arrival",
                f"target unreachable: even the largest current {cap:.4g} A held from t = 0 leaves a gap of "
                f"{np.min(gap) * 1e3:.4g} mm by the arrival time {tf:.4g} s",
            )
    return info


def baselines(ocp: Ocp, samples: int) -> dict[str, tuple[float, Trajectory]]:
    """Constant-current baselines (ideal current driver): ``paper`` holds ``baseline_current``;
    for a soft landing ``same_arrival`` holds the constant current that reaches contact at the
    arrival time (found by bisection), i.e. the constant-current baseline of the same motion."""
    s = ocp.settings
    out = {
        "paper": (float(s["baseline_current"]), simulate(ocp, ocp.grid, None, samples, s["baseline_current"]))
    }
    if ocp.problem != "soft_landing":
        return out
    grid, n = ocp.grid, samples

    def min_gap(i: float) -> float:
        return float(np.min(simulate(ocp, grid, None, n, hold_current=i).z[ocp.z("gap")]))

    i_b = float(brentq(min_gap, 1e-6, ocp.current_cap, xtol=1e-7, rtol=1e-6))
    out["same_arrival"] = (i_b, simulate(ocp, grid, None, n, hold_current=i_b))
    return out


# ---------------------------------------------------------------------------------------------- driver


@dataclass
class Outcome:
    """A solved schedule: problem, solution, its simulated prediction and the baselines."""

    ocp: Ocp
    solution: Solution
    prediction: Trajectory
    baselines: dict[str, tuple[float, Trajectory]]
    feasibility: dict[str, Any]
    backoff: dict[str, float]
    refinements: int
    samples: int
    wall_time: float


def samples_per_interval(ocp: Ocp) -> int:
    """Prediction samples per control interval: about one per macro step of the scene."""
    step = float(ocp.scene.master["step"]) if ocp.scene.master else 0.0
    dt = float(np.max(np.diff(ocp.grid)))
    return int(np.clip(round(dt / step) if step > 0 else 10, 4, 100))


def _prediction_excess(ocp: Ocp, pred: Trajectory) -> dict[str, float]:
    """By how much the simulated prediction misses each constraint (positive: missed)."""
    s = ocp.settings
    z = pred.z
    out = {"temperature_max": float(np.max(z[ocp.z("temperature")]) - ocp.temperature_bound)}
    need = float(s["holding_force"])
    if ocp.problem == "soft_landing":
        out["approach_speed_max"] = float(-z[ocp.z("gap_rate"), -1] - s["approach_speed_max"])
        out["arrival"] = float(z[ocp.z("gap"), -1])
        if need > 0:
            out["holding_force"] = need - float(z[ocp.z("holding_force"), -1])
    elif need > 0:
        on = pred.time >= float(s["ramp"]) - 1e-12
        out["holding_force"] = need - float(np.min(z[ocp.z("holding_force"), on]))
    return out


MARGINS = {"approach_speed_max": 0.02, "holding_force": 0.01}
"""Relative margin to the bound the NLP keeps from the start (the collocation error of the
approach speed is about 2 % on 12.5 ms intervals, of the holding force 0.2 %)."""


def optimise(sc: scene_mod.Scene, verbose: bool = False, refinements: int = 3) -> Outcome:
    """Check, solve, simulate the optimal schedule; where the simulated prediction still misses
    a constraint (by the collocation error), tighten the NLP by the miss and solve again,
    warm-started (at most ``refinements`` times)."""
    t0 = _time.perf_counter()
    ocp = prepare(sc)
    s = ocp.settings
    n = samples_per_interval(ocp)
    feas = check_feasibility(ocp, n)
    ocp.info["prepare_time"] = _time.perf_counter() - t0
    base = baselines(ocp, n)
    ocp.info["baseline_time"] = _time.perf_counter() - t0 - ocp.info["prepare_time"]
    if ocp.problem == "soft_landing":
        guess = base["same_arrival"][1]
    else:
        guess = simulate(ocp, ocp.grid, None, n, hold_current=feas.get("required_current") or 1e-3)
    scale = max(float(guess.energy[-1]), 1e-12)
    bounds = {"approach_speed_max": s["approach_speed_max"] or 0.0, "holding_force": s["holding_force"]}
    backoff = {k: MARGINS[k] * float(v) for k, v in bounds.items() if v}
    if ocp.problem != "soft_landing":
        backoff.pop("approach_speed_max", None)
    sol = solve(ocp, guess, scale, verbose, backoff)
    pred = simulate(ocp, ocp.grid, sol.voltages, n)
    solves = [(sol.status, sol.iterations, sol.solve_time)]
    done = 0
    for _ in range(refinements):
        tight = {}
        for key, e in _prediction_excess(ocp, pred).items():
            if key == "arrival":
                if abs(e) > 0.25 * float(s["gap_tolerance"]):
                    tight[key] = backoff.get(key, 0.0) + e
            elif e > 0:
                tight[key] = (
                    backoff.get(key, 0.0) + e + MARGINS.get(key, 0.01) * float(bounds.get(key) or 1.0)
                )
        if not tight:
            break
        backoff.update(tight)
        sol = solve(ocp, pred, scale, verbose, backoff)
        pred = simulate(ocp, ocp.grid, sol.voltages, n)
        solves.append((sol.status, sol.iterations, sol.solve_time))
        done += 1
    ocp.info["solves"] = solves
    return Outcome(ocp, sol, pred, base, feas, backoff, done, n, _time.perf_counter() - t0)
