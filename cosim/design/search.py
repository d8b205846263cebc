"""The discrete search around the design NLP (docs/design.md, "Method").

* **Magnets by enumeration.**  Every allowed grade (at its minimum remanence) and, with
  ``magnet_size = "catalogue"``, every standard size within the bounds, after one dominance
  rule: the criterion λ is proportional to the magnet's moment and depends on its height only
  through the contact distance, so of two sizes of one height the wider one always wins; only
  the widest size of each height is solved.
* **Wire and turns by rounding and re-optimisation.**  The continuous optimum's wire diameter
  is rounded to the catalogue gauge below and above it (each re-optimised with the gauge's bare
  and overall diameters fixed), the better one is kept, then the turns are rounded to an
  integer and the remaining variables re-optimised.
* **Dense check.**  The NLP imposes λ ≥ 1 + t at :data:`cosim.design.criterion.PATH_FRACTIONS`
  of each path; every solution is re-evaluated on 400 points per path, and where that margin
  falls short of the requirement the floor is raised by the shortfall and the NLP solved again
  (at most :data:`REFINEMENTS` times).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from cosim.design import optimise as opt
from cosim.design.catalogue import Grade
from cosim.design.spec import Spec

REFINEMENTS = 3
ROUNDING_RESERVE = 0.01
"""Margin kept in hand by the continuous and gauge stages, so rounding the turns stays feasible."""


@dataclass
class Search:
    """Every evaluated candidate of a search and the best final one (None: none feasible)."""

    candidates: list[opt.Candidate]
    best: opt.Candidate | None


def magnet_options(spec: Spec) -> list[tuple[Grade, dict[str, float]]]:
    """(grade, fixed magnet variables) of every magnet the search solves (module docstring)."""
    if spec.magnet_size == "continuous":
        return [(g, {}) for g in spec.grades]
    (dlo, dhi), (hlo, hhi) = spec.bounds["magnet_diameter"], spec.bounds["magnet_height"]
    tol = 1e-9
    sizes = [
        (d, h)
        for d, h in spec.catalogues.sizes
        if dlo - tol <= d <= dhi + tol and hlo - tol <= h <= hhi + tol
    ]
    widest: dict[float, float] = {}
    for d, h in sizes:
        widest[h] = max(d, widest.get(h, 0.0))
    return [
        (g, {"magnet_diameter": float(d), "magnet_height": float(h)})
        for g in spec.grades
        for h, d in sorted(widest.items())
    ]


def objective_value(name: str, c: opt.Candidate) -> float:
    """The objective as a quantity to minimise (margin: its negative)."""
    m = c.metrics
    return -m["margin"] if name == "margin" else m[name]


def _solve_checked(spec: Spec, coil: opt.Coil, prob: opt.Problem, stage: str) -> opt.Candidate | None:
    """Solve, evaluate densely and raise the floor by any shortfall (module docstring)."""
    need = spec.constraints["margin"]
    floor_extra = prob.floor_extra
    cand: opt.Candidate | None = None
    for _ in range(REFINEMENTS + 1):
        solved = opt.solve(spec, coil, replace(prob, floor_extra=floor_extra))
        if solved.candidate is None:
            return cand  # the last solution (its dense margin decides whether it is feasible)
        cand = opt.evaluate(spec, coil, replace(solved.candidate, stage=stage))
        floor = max(need, prob.caps.get("margin", -math.inf))
        short = floor - cand.metrics["margin"]
        if short <= 1e-9 or not prob.floor:
            return cand
        floor_extra += 1.05 * short + 1e-6
    return cand


def discrete(
    spec: Spec,
    coil: opt.Coil,
    grade: Grade,
    fixed: dict[str, float],
    objective: str,
    caps: dict[str, float] | None = None,
) -> list[opt.Candidate]:
    """The stages of one magnet: continuous, each neighbouring gauge, then integer turns."""
    caps = caps or {}
    base = opt.Problem(grade=grade, fixed=dict(fixed), objective=objective, caps=caps)
    reserve = replace(base, floor_extra=ROUNDING_RESERVE)
    first = _solve_checked(spec, coil, reserve, "continuous")
    if first is None:
        return []
    out = [first]
    wire_fixed: list[tuple[dict[str, float], float | None]] = [({}, None)]
    if spec.wire == "catalogue":
        lo, hi = spec.bounds["wire_diameter"]
        gauges = [(b, o) for b, o in spec.catalogues.gauges if lo - 1e-12 <= b <= hi + 1e-12]
        below = [g for g in gauges if g[0] <= first.wire_diameter]
        above = [g for g in gauges if g[0] > first.wire_diameter]
        wire_fixed = [({"wire_diameter": float(b)}, float(o)) for b, o in (below[-1:] + above[:1])]
    best: opt.Candidate | None = None
    for wf, overall in wire_fixed:
        if not wf:
            best = first
            break
        prob = replace(reserve, fixed={**base.fixed, **wf}, overall=overall, start=first.values())
        cand = _solve_checked(spec, coil, prob, "gauge")
        if cand is None:
            continue
        out.append(cand)
        if cand.metrics["feasible"] and (
            best is None or objective_value(objective, cand) < objective_value(objective, best)
        ):
            best = cand
    if best is None:
        return out
    wire = {"wire_diameter": best.wire_diameter} if spec.wire == "catalogue" else {}
    finals = []
    for turns in sorted({float(math.floor(best.turns)), float(math.ceil(best.turns))}):
        prob = replace(
            base,
            fixed={**base.fixed, "turns": turns, **wire},
            overall=best.wire_overall if spec.wire == "catalogue" else None,
            start=best.values(),
        )
        final = _solve_checked(spec, coil, prob, "final")
        if final is not None:
            finals.append(final)
    ok = [c for c in finals if c.metrics["feasible"]] or finals
    if ok:
        out.append(min(ok, key=lambda c: objective_value(objective, c)))
    return out


def search(
    spec: Spec,
    coil: opt.Coil,
    objective: str,
    caps: dict[str, float] | None = None,
    magnets: list[tuple[Grade, dict[str, float]]] | None = None,
) -> Search:
    """Every magnet option through :func:`discrete`; the best feasible final candidate."""
    cands: list[opt.Candidate] = []
    for grade, fixed in magnets if magnets is not None else magnet_options(spec):
        cands.extend(discrete(spec, coil, grade, fixed, objective, caps))
    finals = [c for c in cands if c.stage == "final" and c.metrics["feasible"]]
    best = min(finals, key=lambda c: objective_value(objective, c)) if finals else None
    return Search(cands, best)


def most_margin(
    spec: Spec, coil: opt.Coil, magnets: list[tuple[Grade, dict[str, float]]] | None = None
) -> tuple[opt.Solved | None, float]:
    """The largest worst-case margin any continuous design within the bounds reaches (no floor),
    with what binds there: the diagnosis of an infeasible spec."""
    best: opt.Solved | None = None
    best_margin = -math.inf
    for grade, fixed in magnets if magnets is not None else magnet_options(spec):
        solved = opt.solve(
            spec, coil, opt.Problem(grade=grade, fixed=dict(fixed), objective="margin", floor=False)
        )
        if solved.candidate is None:
            best = best or solved
            continue
        m = opt.evaluate(spec, coil, solved.candidate).metrics["margin"]
        if m > best_margin:
            best, best_margin = solved, m
    return best, best_margin


def pareto(
    spec: Spec, coil: opt.Coil, pair: tuple[str, str], points: int
) -> tuple[list[opt.Candidate], list[opt.Candidate]]:
    """(front, every candidate) of objectives ``pair = (A, B)``: B optimised under caps on A
    swept between A's own optimum and A at B's optimum (the epsilon-constraint method), with
    the magnet of B's optimum."""
    a, b = pair
    first, second = search(spec, coil, a), search(spec, coil, b)
    cands = first.candidates + second.candidates
    if first.best is None or second.best is None:
        return [], cands
    lo, hi = objective_value(a, first.best), objective_value(a, second.best)
    front = [first.best]
    magnet = [(second.best.grade, magnet_fixed(spec, second.best))]
    for level in np.linspace(lo, hi, points)[1:-1]:
        cap = {a: (-level if a == "margin" else level)}
        res = search(spec, coil, b, cap, magnet)
        cands.extend(res.candidates)
        if res.best is not None:
            front.append(res.best)
    front.append(second.best)
    return front, cands


def magnet_fixed(spec: Spec, c: opt.Candidate) -> dict[str, float]:
    """The fixed magnet variables of candidate ``c`` (catalogue sizes), for a search that keeps its magnet."""
    if spec.magnet_size == "continuous":
        return {}
    return {"magnet_diameter": c.magnet_diameter, "magnet_height": c.magnet_height}


def knee(front: list[opt.Candidate], pair: tuple[str, str]) -> opt.Candidate:
    """The front point closest to the utopia point, both objectives normalised to [0, 1]."""
    vals = np.array([[objective_value(n, c) for n in pair] for c in front])
    span = np.where(np.ptp(vals, axis=0) > 0, np.ptp(vals, axis=0), 1.0)
    dist = np.linalg.norm((vals - vals.min(axis=0)) / span, axis=1)
    return front[int(np.argmin(dist))]
