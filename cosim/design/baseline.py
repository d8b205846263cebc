"""The paper's own design as the baseline (docs/design.md, "Baseline").

* its *capture box*: the largest cube of target offsets, centred on the scene's offset (the
  paper's [25, 10, 4] mm), whose eight corners it still closes by the criterion (bisection on the
  half-width);
* the *designed capture box at equal mass*: the largest such cube some design of the spec's
  variables closes with a coil no heavier than the paper's (bisection on the half-width, each
  step the most-margin NLP with the mass capped), then its discrete design;
* the *lightest design* that closes the scene's own offset with the spec's margin.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from cosim.design import optimise as opt
from cosim.design import search as srch
from cosim.design import verify as ver
from cosim.design.spec import Spec

BISECTIONS = 7
"""Halvings of the half-width interval (resolution: the interval over 2^7)."""


@dataclass
class Baseline:
    center: np.ndarray  # (3,) [m] the scene's offset
    paper_mass: float  # [kg]
    paper_halfwidth: float  # [m]
    designed_halfwidth: float  # [m]
    designed: opt.Candidate | None
    lightest: opt.Candidate | None
    candidates: list[opt.Candidate]


def corners(center: np.ndarray, w: float) -> np.ndarray:
    """(8, 3) corners of the cube of half-width ``w`` [m] about ``center`` [m]."""
    return np.array([center + w * np.array(s) for s in itertools.product((-1.0, 1.0), repeat=3)])


def largest(closes: Callable[[float], bool], high: float) -> float:
    """The largest w in [0, high] with ``closes(w)`` (assumed monotone: a bigger box is harder); 0 if none."""
    if closes(high):
        return high
    if not closes(0.0):
        return 0.0
    lo, hi = 0.0, high
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if closes(mid) else (lo, mid)
    return lo


def _at(spec: Spec, offsets: np.ndarray, **constraints: float) -> Spec:
    box = (offsets.min(axis=0), offsets.max(axis=0)) if len(offsets) > 1 else None
    return replace(spec, offsets=offsets, box=box, constraints={**spec.constraints, **constraints})


def paper_margin(spec: Spec, offsets: np.ndarray) -> float:
    """Worst capture margin of the scene's own design over ``offsets`` (n, 3) [m]."""
    pts = ver.Points(np.asarray(offsets), np.full(len(offsets), spec.pressures[0]))
    return float(np.min(ver.predicted_margins(spec, None, pts)))


def baseline(spec: Spec, coil: opt.Coil) -> Baseline:
    """The three comparisons of the module docstring (predictions; verification is the caller's)."""
    center = np.asarray(spec.scene.parts[spec.magnet]["offset"], dtype=float)
    base = ver.baseline_properties(spec)
    high = 0.5 * (float(np.linalg.norm(center)) - base["contact"])  # corners stay away from contact
    w_paper = largest(lambda w: paper_margin(spec, corners(center, w)) >= 0.0, high)

    def equal(w: float) -> Spec:
        return _at(spec, corners(center, w), fingertip_mass=base["mass"], margin=0.0)

    w_design = largest(lambda w: srch.most_margin(equal(w), coil)[1] >= 0.0, high)
    designed = srch.search(equal(w_design), coil, "margin")
    for _ in range(3):  # rounding to the catalogue may lose the last fraction of a millimetre
        if designed.best is not None or w_design <= 0:
            break
        w_design = max(0.0, w_design - high / 2**BISECTIONS)
        designed = srch.search(equal(w_design), coil, "margin")
    lightest = srch.search(_at(spec, center[None, :]), coil, "mass")
    return Baseline(
        center=center,
        paper_mass=float(base["mass"]),
        paper_halfwidth=w_paper,
        designed_halfwidth=w_design,
        designed=designed.best,
        lightest=lightest.best,
        candidates=designed.candidates + lightest.candidates,
    )


def spec_for(spec: Spec, b: Baseline, which: str) -> Spec:
    """The spec a baseline design was found for (``designed`` or ``lightest``), for re-evaluation."""
    if which == "designed":
        return _at(spec, corners(b.center, b.designed_halfwidth), fingertip_mass=b.paper_mass, margin=0.0)
    return _at(spec, b.center[None, :])


def summary(b: Baseline) -> list[str]:
    """Lines for the report."""
    mm = 1e3
    lines = [
        f"paper design ({b.paper_mass * 1e3:.3g} g coil): closes the cube of half-width "
        f"{b.paper_halfwidth * mm:.3g} mm about {np.round(b.center * mm, 3).tolist()} mm (criterion)",
    ]
    if b.designed is not None:
        lines.append(
            f"designed at equal mass ({b.designed.metrics['mass'] * 1e3:.3g} g): half-width "
            f"{b.designed_halfwidth * mm:.3g} mm ({ver.describe(b.designed)})"
        )
    if b.lightest is not None:
        lines.append(
            f"lightest design closing {np.round(b.center * mm, 3).tolist()} mm with margin "
            f"{b.lightest.metrics['margin']:.3g}: {b.lightest.metrics['mass'] * 1e3:.3g} g ({ver.describe(b.lightest)})"
        )
    if not math.isfinite(b.paper_halfwidth):
        lines.append("paper design: no capture box")
    return lines
