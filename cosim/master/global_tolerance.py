"""Global error control of the adaptive master: passes at decreasing tolerances (docs/numerics.md).

The adaptive master's ``tolerance`` bounds the error estimate of every step (a
*local* error).  On a system that amplifies errors (the magnetic attraction of
the guidance scene is statically unstable: its negative stiffness grows as
``1/r⁵`` up to contact) the error of the whole run is many times the local
tolerance.  ``tolerance_control = "global"`` makes ``tolerance`` a bound on the
error of the whole run, in the measure of ``cosim accuracy``::

    d(Y, Z) = max over ports p of the non-constant units, components c and output times t_k of
              |y_pc(t_k) - z_pc(t_k)| / s_p,   s_p = max_{t, c} |z_pc(t)|   (1 if Z_p is 0)

by re-integration (Shampine's global error estimate by re-solving with a
reduced tolerance).  Pass ``j`` runs the adaptive master with the local
tolerance ``τ_j`` (``τ_0 = tolerance``), the largest step
``H_j = step_max / 2^j`` (``step_max`` defaults to ``step``; at least
``2 step_min``) and the units' integrators at
``rtol_j = min(rtol, RTOL_PER_TOLERANCE · τ_j)``: every source of error
shrinks from pass to pass, also where the step sits at its upper bound and the
local estimate is below every tolerance (there, a tighter tolerance alone
changes nothing and the difference of two passes would not see the error).  With ``d_j = d(Y_{j-1}, Y_j)``
and the contraction ``ρ_j = e_j / e_{j-1}`` of the (unknown) errors ``e_j``
from pass to pass, ``e_j ≤ ρ_j / (1 - ρ_j) · d_j``.  ``ρ`` is estimated by
``d_j / d_{j-1}`` and taken at least ``RHO_MIN = 1/2`` (at most ``RHO_MAX``),
so the estimate ``E_j = ρ/(1-ρ) · d_j`` is at least ``d_j``.  The run ends at
the first pass with ``E_j ≤ tolerance`` and returns that pass's result, or
after ``max_passes`` passes with the message that the tolerance was not met.
The next local tolerance is ``τ_{j+1} = τ_j / 10`` (a fixed factor: on the
guidance scene an adaptive factor from the observed exponent of ``d ∝ τ^α``
tightened too far, 118 s against 74 s for tolerance 1e-4 at the same
accuracy).

The returned :class:`~cosim.master.master.Result` is the last pass's (its samples,
step counts and events); ``wall_time`` and the counts of ``COST_STATS``
(right-hand-side and algebraic evaluations, integrator steps) are sums over
the passes (the cost), and the
stats gain ``passes``, ``global_error_estimate``, ``global_tolerance_met`` and
the per-pass lists (JSON) ``pass_tolerances``, ``pass_rtols``,
``pass_step_max``, ``pass_differences``, ``pass_wall_times``, ``pass_macro_steps``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from cosim.master.master import Master, MasterSettings, Result
from cosim.units import ConstantUnit, Unit

RTOL_PER_TOLERANCE = 1e-3  # unit rtol per unit of local tolerance: restarts cost ~rtol per step
RTOL_FLOOR = 1e-12  # tighter than this CVODE only adds round-off
RHO_MIN = 0.5  # assumed (at least) error contraction from pass to pass
RHO_MAX = 0.9  # above this the passes do not converge; the estimate is capped here
FACTOR = 0.1  # a pass tightens the local tolerance tenfold
COST_STATS = ("rhs_evaluations", "integrator_steps", "algebraic_evaluations")
"""Statistics summed over the passes (the cost of the run); the others are the returned pass's."""


def difference(fine: Result, coarse: Result, keys: Sequence[str]) -> tuple[float, str]:
    """``d(coarse, fine)`` of the module docstring on their common output times, and the worst port."""
    t_f, t_c = np.asarray(fine.time), np.asarray(coarse.time)
    scale_t = max(abs(float(t_f[-1])), 1.0) * 1e-12
    j = np.searchsorted(t_c, t_f)
    j = np.clip(j, 0, len(t_c) - 1)
    both = np.abs(t_c[j] - t_f) <= scale_t
    i_f, i_c = np.nonzero(both)[0], j[both]
    worst, where = 0.0, ""
    for key in keys:
        z = np.asarray(fine.outputs[key])
        s = float(np.max(np.abs(z))) or 1.0
        e = float(np.max(np.abs(np.asarray(coarse.outputs[key])[i_c] - z[i_f]))) / s if len(i_f) else math.inf
        if e > worst or not where:
            worst, where = e, key
    return worst, where


def compared_ports(units: Sequence[Unit]) -> list[str]:
    """``unit.port`` of every output of the non-constant units (the ports ``d`` runs over)."""
    return [f"{u.name}.{p}" for u in units if not isinstance(u, ConstantUnit) for p in u.outputs_]


def run(
    units: Sequence[Unit],
    connections: Sequence[Any],
    settings: MasterSettings,
    fixed_inputs: dict[tuple[str, str], np.ndarray] | None = None,
    monitors: Sequence[Any] = (),
) -> Result:
    """One co-simulation: the master directly, or the global-tolerance passes (module docstring).

    The units are initialised by every pass and left open (the caller closes them)."""
    if not (settings.adaptive and settings.tolerance_control == "global"):
        return Master(list(units), list(connections), settings, fixed_inputs, list(monitors)).run()
    settings.check()
    target = settings.tolerance
    keys = compared_ports(units)
    rtols = {u.name: float(u.rtol) for u in units if hasattr(u, "rtol")}
    tol = target
    cap = settings.step_max or settings.step
    passes: list[dict[str, float]] = []
    prev: Result | None = None
    estimate, result = math.inf, None
    diffs: list[float] = []
    try:
        for _ in range(settings.max_passes):
            rtol_j = {n: max(RTOL_FLOOR, min(r, RTOL_PER_TOLERANCE * tol)) for n, r in rtols.items()}
            for u in units:
                if u.name in rtol_j:
                    u.rtol = rtol_j[u.name]  # type: ignore[attr-defined]
            st = dataclasses.replace(settings, tolerance=tol, step_max=cap, tolerance_control="local")
            result = Master(list(units), list(connections), st, fixed_inputs, list(monitors)).run()
            d = math.nan
            if result.status == "ok" and prev is not None:
                d, _ = difference(result, prev, keys)
                diffs.append(d)
                rho = RHO_MIN
                if len(diffs) >= 2 and diffs[-2] > 0:
                    rho = min(max(diffs[-1] / diffs[-2], RHO_MIN), RHO_MAX)
                estimate = rho / (1.0 - rho) * d
            passes.append(
                {
                    "tolerance": tol,
                    "rtol": min(rtol_j.values()) if rtol_j else math.nan,
                    "step_max": cap,
                    "difference": d,
                    "wall_time": result.wall_time,
                    "macro_steps": float(result.stats.get("macro_steps", 0)),
                    **{k: float(result.stats.get(k, 0)) for k in COST_STATS},
                }
            )
            if result.status != "ok" or estimate <= target:
                break
            prev = result
            tol *= FACTOR
            cap = max(cap / 2.0, 2.0 * settings.min_step())
    finally:
        for u in units:
            if u.name in rtols:
                u.rtol = rtols[u.name]  # type: ignore[attr-defined]
    assert result is not None  # max_passes >= 2 (checked)
    return _annotate(result, passes, estimate, target)


def _annotate(result: Result, passes: list[dict[str, float]], estimate: float, target: float) -> Result:
    met = result.status == "ok" and estimate <= target
    stats: dict[str, Any] = dict(result.stats)
    for key in COST_STATS:
        if key in stats:
            stats[key] = type(stats[key])(sum(p[key] for p in passes))
    stats.update(
        {
            "passes": len(passes),
            "global_error_estimate": float(estimate) if math.isfinite(estimate) else -1.0,
            "global_tolerance_met": int(met),
            "pass_tolerances": json.dumps([p["tolerance"] for p in passes]),
            "pass_rtols": json.dumps([p["rtol"] for p in passes]),
            "pass_step_max": json.dumps([p["step_max"] for p in passes]),
            "pass_differences": json.dumps(
                [None if math.isnan(p["difference"]) else p["difference"] for p in passes]
            ),
            "pass_wall_times": json.dumps([p["wall_time"] for p in passes]),
            "pass_macro_steps": json.dumps([int(p["macro_steps"]) for p in passes]),
        }
    )
    message = result.message
    if result.status == "ok" and not met:
        note = (
            f"global tolerance {target:g} not met after {len(passes)} passes "
            f"(estimated error {estimate:.3g}; local tolerance reached {passes[-1]['tolerance']:.3g})"
        )
        message = f"{message}; {note}" if message else note
    elif result.status != "ok":
        note = (
            f"global tolerance control: pass {len(passes)} at local tolerance {passes[-1]['tolerance']:.3g}"
        )
        message = f"{note}: {message}" if message else note
    wall = float(sum(p["wall_time"] for p in passes))
    return dataclasses.replace(result, stats=stats, message=message, wall_time=wall)


__all__ = ["RTOL_PER_TOLERANCE", "compared_ports", "difference", "run"]
