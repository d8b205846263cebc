"""The optimal-control NLP of a current schedule: direct collocation in CasADi's ``Opti``.

Radau collocation of degree ``collocation_degree`` with one element per control interval
(the element end is a collocation point, so the nodes need no variables of their own); the
model is the assembly's compiled function without the contact law (``Ocp.f_nlp``, exact
first and second derivatives); IPOPT with the exact Hessian where the model carries second
derivatives (else a limited-memory one).  A failed solve names the most violated constraint
group at IPOPT's last iterate (:class:`ScheduleInfeasible`).
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from cosim.errors import CosimError

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
FEASIBLE = 1e-6
"""Largest scaled constraint violation of a point accepted as feasible."""
MAP: tuple[Any, ...] = ("thread", 2)
"""How the model is mapped over the collocation points (CasADi map: parallelisation, threads)."""
IPOPT_OPTIONS: dict[str, Any] = {}
"""Extra IPOPT options merged into every solve (for experiments; empty by default)."""
STATE_SCALE = {"rad": 0.1, "rad/s": 1.0, "A": 0.1, "K": 1.0}
"""Typical magnitude of a state by its unit (the NLP's variable scaling)."""


class ScheduleInfeasible(CosimError):
    """The requested schedule cannot exist; the message names the constraint."""

    def __init__(self, constraint: str, why: str) -> None:
        self.constraint = constraint
        super().__init__(f"schedule infeasible: {constraint}: {why}")


def _collocation(degree: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Radau points ``tau`` (with 0), derivative matrix ``C``, end weights ``D``, quadrature ``B``."""
    tau = np.array([0.0] + list(ca.collocation_points(degree, "radau")))
    C = np.zeros((degree + 1, degree + 1))
    D = np.zeros(degree + 1)
    B = np.zeros(degree + 1)
    for j in range(degree + 1):
        p = np.poly1d([1.0])
        for r in range(degree + 1):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        D[j] = p(1.0)
        dp = np.polyder(p)
        C[j] = [dp(t) for t in tau]
        B[j] = np.polyint(p)(1.0)
    return tau, C, D, B


@dataclass
class Solution:
    voltages: np.ndarray  # (N,) [V]
    nodes: np.ndarray  # collocation states at the grid nodes (nx, N+1)
    status: str
    iterations: int
    solve_time: float  # [s]
    energy: float  # [J] collocation quadrature
    sizes: dict[str, int]
    certified: bool = True  # IPOPT reported success (else: a feasible point where it stalled)


def _interp(guess: Any, t: np.ndarray) -> np.ndarray:
    return np.array([np.interp(t, guess.time, row) for row in guess.x])


def solve(
    ocp: Any,
    guess: Any,
    energy_scale: float,
    verbose: bool = False,
    backoff: dict[str, float] | None = None,
) -> Solution:
    """Direct collocation NLP in ``Opti``, solved by IPOPT; infeasibility is diagnosed by name.

    ``backoff`` tightens constraints of the NLP by the discretisation error measured on the
    simulated prediction: ``approach_speed_max`` [m/s], ``temperature_max`` [K],
    ``holding_force`` [N] (added to the requirement) and ``arrival`` [m] (the NLP's gap at the
    arrival is ``-arrival``; the NLP model has no contact law, so a negative gap is harmless)."""
    s = ocp.settings
    bo = dict(backoff or {})
    d = int(s["collocation_degree"])
    tau, C, D, B = _collocation(d)
    grid = ocp.grid
    N = len(grid) - 1
    h = np.diff(grid)
    nx = ocp.model.x.shape[0]
    xs = ca.DM([STATE_SCALE.get(u, 1.0) for u in ocp.model.state_units])
    x0 = ca.DM(ocp.model.x0)
    P = ca.DM(ocp.model.P0)
    tc = np.concatenate([grid[k] + h[k] * tau[1:] for k in range(N)])

    # Radau collocation includes the element end (tau = 1): the last collocation state of
    # interval k is the node k + 1, so nodes need no variables of their own
    opti = ca.Opti()
    Xc = opti.variable(nx, N * d)
    V = opti.variable(N)
    opti.set_linear_scale(Xc, ca.repmat(xs, 1, N * d), ca.repmat(x0, 1, N * d))
    opti.set_linear_scale(V, float(s["voltage_max"]))
    xdot_c, z_c = ocp.f_nlp.map(N * d, *MAP)(Xc, ca.kron(V.T, ca.DM.ones(1, d)), ca.repmat(P, 1, N * d))
    last = [k * d + d - 1 for k in range(N)]  # columns of the nodes 1..N
    z_n = z_c[:, last]
    cons: dict[str, list[Any]] = {}

    def add(group: str, expr: Any) -> None:
        """An inequality ``expr <= 0``, scaled to O(1), of the named constraint group."""
        cons.setdefault(group, []).append(expr)

    for k in range(N):
        start = x0 if k == 0 else Xc[:, last[k - 1]]
        Xall = ca.horzcat(start, Xc[:, k * d : (k + 1) * d])
        res = (Xall @ C[:, 1:] - h[k] * xdot_c[:, k * d : (k + 1) * d]) / ca.repmat(xs, 1, d)
        opti.subject_to(ca.vec(res) == 0)
        cons.setdefault("dynamics", []).append(res)
    energy = 0
    for k in range(N):
        energy += h[k] * ca.dot(ca.DM(B[1:]), z_c[ocp.z("power"), k * d : (k + 1) * d].T)
    vmax, imax = float(s["voltage_max"]), float(s["current_max"])
    opti.subject_to(opti.bounded(-1.0, V / vmax, 1.0))
    add("current_max", ca.vertcat(z_c[ocp.z("current"), :], -z_c[ocp.z("current"), :]) / imax - 1.0)
    add(
        "temperature_max",
        z_c[ocp.z("temperature"), :] - (ocp.temperature_bound - bo.get("temperature_max", 0)),
    )
    need = float(s["holding_force"]) + bo.get("holding_force", 0.0) if s["holding_force"] > 0 else 0.0
    fscale = max(need, 1.0)
    if ocp.problem == "soft_landing":
        gtol = float(s["gap_tolerance"])
        add("gap >= 0 before the arrival", -z_c[ocp.z("gap"), : N * d - 1] / gtol)
        arrival = (z_n[ocp.z("gap"), N - 1] + bo.get("arrival", 0.0)) / gtol
        opti.subject_to(arrival == 0)
        cons["arrival"] = [arrival]
        vapp = float(s["approach_speed_max"]) - bo.get("approach_speed_max", 0.0)
        add("approach_speed_max", -z_n[ocp.z("gap_rate"), N - 1] / vapp - 1.0)
        if need > 0:
            add("holding_force", (need - z_n[ocp.z("holding_force"), N - 1]) / fscale)
    elif need > 0:
        k_on = int(np.searchsorted(grid, float(s["ramp"]) - 1e-12))  # first node at or after the ramp
        add("holding_force", (need - z_c[ocp.z("holding_force"), max(k_on * d - 1, 0) :]) / fscale)
    for group, exprs in cons.items():
        if group not in ("dynamics", "arrival"):
            for e in exprs:
                opti.subject_to(ca.vec(e) <= 0)
    opti.minimize(energy / energy_scale)

    opti.set_initial(Xc, _interp(guess, tc))
    opti.set_initial(V, _initial_voltages(guess, grid, vmax))
    exact = bool(ocp.info.get("exact_hessian", False))
    opti.solver("ipopt", {"print_time": False}, _ipopt_options(s, verbose, exact))
    sol, status, iterations, wall = _run(opti, cons)
    return Solution(
        voltages=np.asarray(sol.value(V)).reshape(-1),
        nodes=np.hstack([ocp.model.x0[:, None], np.asarray(sol.value(Xc))[:, last]]),
        status=status,
        iterations=iterations,
        solve_time=wall,
        energy=float(sol.value(energy)),
        sizes={"variables": int(opti.nx), "constraints": int(opti.ng)},
        certified=status in SUCCESS,
    )


def _initial_voltages(guess: Any, grid: np.ndarray, vmax: float) -> np.ndarray:
    """The initial guess of the interval voltages [V]: the guess's mean voltage over each
    interval ``[grid[k], grid[k + 1])``, clipped to ``[-vmax, vmax]``."""
    vg = np.array(
        [
            np.mean(guess.voltage[(guess.time >= grid[k]) & (guess.time < grid[k + 1])])
            for k in range(len(grid) - 1)
        ]
    )
    return np.clip(vg, -vmax, vmax)


def _ipopt_options(s: dict[str, Any], verbose: bool, exact: bool = False) -> dict[str, Any]:
    """IPOPT's options for the schedule settings ``s`` (``exact``: the exact Hessian of the
    Lagrangian, else a limited-memory one), with :data:`IPOPT_OPTIONS` merged in."""
    ipopt: dict[str, Any] = {
        "max_iter": int(s["max_iterations"]),
        "tol": 1e-6,
        "print_level": 5 if verbose else 0,
        "sb": "yes",
    }
    if exact:
        # the exact Hessian with the constraint block always regularised: without it the inertia
        # correction raised only the Hessian shift (to 1e16) and stopped with Error_In_Step_Computation
        # on the bundled soft landing; with it: Solve_Succeeded (docs/scheduling.md, "Convergence")
        ipopt.update({"hessian_approximation": "exact", "perturb_always_cd": "yes"})
    else:
        ipopt.update(
            {
                "hessian_approximation": "limited-memory",
                # acceptable: feasible and the energy settled (L-BFGS converges slowly near the optimum)
                "acceptable_tol": 1e10,
                "acceptable_constr_viol_tol": 1e-8,
                "acceptable_obj_change_tol": 1e-5,
                "acceptable_iter": 5,
                "limited_memory_max_history": 30,
                # monotone barrier: with the adaptive strategy the KKT system of the limited-memory
                # Hessian became singular near the optimum (docs/scheduling.md, "Convergence")
                "mu_strategy": "monotone",
            }
        )
    ipopt.update(IPOPT_OPTIONS)
    return ipopt


def _run(opti: Any, cons: dict[str, list[Any]]) -> tuple[Any, str, int, float]:
    """Solve ``opti`` -> (solution or IPOPT's last iterate, return status, iterations, wall time [s]).

    A solve that IPOPT does not report as a success is accepted only if its point is feasible
    (IPOPT may stall at a feasible point with a limited-memory Hessian near the optimum: a valid
    schedule, reported as not certified); otherwise :func:`_diagnose` names the constraint."""
    t0 = _time.perf_counter()
    try:
        sol: Any = opti.solve()
    except RuntimeError:
        sol = opti.debug
    wall = _time.perf_counter() - t0
    stats = opti.stats()
    status = str(stats.get("return_status", "unknown"))
    iterations = int(stats.get("iter_count", -1))
    if status not in SUCCESS:
        viol = _violations(sol, cons)
        if max(viol.values()) > FEASIBLE or status == "Infeasible_Problem_Detected":
            _diagnose(viol, status, iterations)
    return sol, status, iterations, wall


def _violations(sol: Any, cons: dict[str, list[Any]]) -> dict[str, float]:
    """Largest scaled violation of every constraint group at the solver's point."""
    out = {}
    for group, exprs in cons.items():
        vals = np.concatenate([np.atleast_1d(np.asarray(sol.value(ca.vec(e)))).reshape(-1) for e in exprs])
        out[group] = float(np.max(np.abs(vals))) if group in ("dynamics", "arrival") else float(np.max(vals))
    return out


def _diagnose(viol: dict[str, float], status: str, iterations: int) -> None:
    """Name the most violated constraint (other than the dynamics, if any is violated) and raise."""
    named = {k: v for k, v in viol.items() if k != "dynamics" and v > FEASIBLE}
    name = max(named, key=lambda k: named[k]) if named else max(viol, key=lambda k: viol[k])
    worst = viol[name]
    what = {
        "temperature_max": "the winding temperature limit",
        "current_max": "the current limit",
        "approach_speed_max": "the approach-speed bound at contact",
        "arrival": "reaching the target (gap = 0) at the arrival time",
        "holding_force": "the holding force",
        "gap >= 0 before the arrival": "no contact before the arrival time",
        "dynamics": "the model dynamics (no consistent trajectory found)",
    }.get(name, name)
    raise ScheduleInfeasible(
        name,
        f"cannot be met together with the other constraints: {what} is violated by {worst:.3g} "
        f"(scaled) at the solver's last iterate (IPOPT: {status} after {iterations} iterations)",
    )
