"""Gauss-Seidel refreshes only the algebraic units a unit's inputs depend on (cosim.master.master).

Before each unit of a Gauss-Seidel sweep the master evaluates the algebraic units upstream of
that unit's inputs; the others are evaluated where they are needed.  The result must be the
same, bit for bit, as refreshing every algebraic unit before every unit, at fewer evaluations.
"""

from __future__ import annotations

import numpy as np

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.master import Master

STOP = 0.02  # [s]: 40 macro steps of the guidance scene


def _run(full: bool):
    sc = scene_mod.load("guidance")
    asm = builder.assemble(sc, stop_time=STOP)
    st = asm.settings
    st.algorithm, st.extrapolation = "gauss-seidel", 1  # (with hold the first unit is never refreshed)
    master = Master(asm.units, asm.connections, st, asm.fixed_inputs, asm.monitors)
    if full:  # the former behaviour: every algebraic unit before every unit
        master._upstream = {name: list(master.algebraic) for name in master._upstream}
    try:
        return master, master.run()
    finally:
        master.close()


def test_upstream_refresh_is_bit_identical_and_cheaper():
    master, part = _run(full=False)
    _, full = _run(full=True)
    # the coil's inputs (its voltage) are fixed: no magnetic evaluation before it
    assert master._upstream["coil"] == [] and [u.name for u in master._upstream["finger"]] == ["magnetics"]
    assert part.status == full.status == "ok"
    for key in full.outputs:
        np.testing.assert_array_equal(part.outputs[key], full.outputs[key])
    # one magnetic evaluation saved per sweep (the one before the coil)
    saved = full.stats["algebraic_evaluations"] - part.stats["algebraic_evaluations"]
    assert saved == part.stats["coupling_sweeps"] >= part.stats["macro_steps"]
