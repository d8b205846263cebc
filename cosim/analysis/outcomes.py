"""The outcome of a run: what the paper claims beside what the simulation finds.

Each part type contributes the outcome lines of its ``[report]`` key
(:attr:`cosim.parts.base.PartType.outcome`): the tip distance and the static equilibrium of a
finger pair (:mod:`cosim.parts.finger`), the lift thresholds of a plate
(:mod:`cosim.parts.plate`), the contact time of a magnetic pair (:mod:`cosim.parts.magnetics`).
"""

from __future__ import annotations

import xarray as xr

from cosim.assembly.builder import Assembly
from cosim.parts import REGISTRY


def describe(assembly: Assembly, ds: xr.Dataset) -> xr.Dataset:
    """Add the scene's outcome (``attrs["outcome"]``, one finding per line) and its variables."""
    if assembly.scene.report is None:
        return ds
    lines: list[str] = []
    for part_type in REGISTRY.values():
        if part_type.outcome is not None:
            ds, more = part_type.outcome(assembly, ds)
            lines += more
    ds.attrs["outcome"] = "\n".join(lines)
    return ds
