"""The largest force pulse a grasp survives: bisection on a ``held_object`` scene's pulse amplitude.

One run per amplitude (the scene as it is, ``pulse_amplitude`` overridden).  A run survives
when :func:`cosim.parts.held_object.verdict` says so: at the end the object is within the
part's ``hold_tolerance`` of its held pose (the centre at the pulse start) and touches the hand
(a fingertip or the palm).  The search assumes that survival is monotonic in the amplitude (a
larger pulse of the same shape never does better); every run is returned, so a reader can see
it.  :func:`largest_pulse` first grows the upper bound by doubling until a run fails, then
bisects until the bracket is narrower than ``resolution``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.assembly import builder, results
from cosim.config import scene as scene_mod
from cosim.errors import CosimError, InputError
from cosim.parts import held_object

MAX_DOUBLINGS = 8
"""Most doublings of the upper bound before the search gives up (the grasp survives 256 x)."""


@dataclass
class PulseSearch:
    """The bisection's result: amplitudes [N]."""

    survived: float
    """The largest amplitude that survived (0 if even the first pulse was lost)."""
    lost: float
    """The smallest amplitude that was lost (``inf``: none within the doublings)."""
    resolution: float
    runs: list[tuple[float, bool, float]] = field(default_factory=list)
    """Every run: (amplitude [N], survived, final displacement [m])."""
    held_without_pulse: bool = True


def _object(sc: scene_mod.Scene) -> str:
    name = (sc.report or {}).get("held_object", "")
    if not name:
        raise InputError(sc.source, "report.held_object", "expected the held_object part to judge")
    return str(name)


def survives(
    sc_source: str | Path, overrides: dict[str, Any], amplitude: float, obj: str
) -> tuple[bool, float]:
    """One run at pulse ``amplitude`` [N]: (survived, final displacement [m])."""
    sc = scene_mod.load(sc_source, {**overrides, f"parts.{obj}.pulse_amplitude": f"{amplitude!r} N"})
    assembly = builder.assemble(sc)
    result = builder.simulate(assembly)
    if result.status not in ("ok", "inaccurate"):
        raise CosimError(f"pulse {amplitude:g} N: the run failed ({result.message}); no verdict")
    ds = results.to_dataset(result, {}, sc.report)
    return held_object.verdict(ds, sc.parts[obj]["hold_tolerance"]), float(ds["final_displacement"])


def largest_pulse(
    scene: str | Path, overrides: dict[str, Any] | None = None, start: float = 1.0, resolution: float = 0.05
) -> PulseSearch:
    """Bracket and bisect the largest pulse amplitude [N] the grasp of ``scene`` survives, to
    ``resolution`` [N], starting from the upper guess ``start`` [N] (module docstring)."""
    if start <= 0 or resolution <= 0:
        raise InputError(str(scene), "largest_pulse", "expected positive start and resolution [N]")
    overrides = dict(overrides or {})
    obj = _object(scene_mod.load(scene, overrides))
    search = PulseSearch(0.0, float("inf"), resolution)
    ok, disp = survives(scene, overrides, 0.0, obj)
    search.runs.append((0.0, ok, disp))
    if not ok:  # not even held without a pulse: nothing to search
        search.held_without_pulse, search.lost = False, 0.0
        return search
    high = start
    for _ in range(MAX_DOUBLINGS):
        ok, disp = survives(scene, overrides, high, obj)
        search.runs.append((high, ok, disp))
        if not ok:
            search.lost = high
            break
        search.survived, high = high, 2.0 * high
    else:
        return search
    while search.lost - search.survived > resolution:
        mid = 0.5 * (search.survived + search.lost)
        ok, disp = survives(scene, overrides, mid, obj)
        search.runs.append((mid, ok, disp))
        if ok:
            search.survived = mid
        else:
            search.lost = mid
    return search
