"""The per-step fast path of co-simulation FMUs (cosim.units.fmu_cs.FmuCoSimulationUnit.fast_step).

Both FMI versions bind their ``doStep`` and ``get`` C calls once, ``get`` writing into the row of
the block itself; stepping through them gives the outputs of the general ``step``/``outputs``
calls bit for bit (the Reference FMUs' VanDerPol).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cosim.units.fmu_cs import FmuCoSimulationUnit

DATA = Path(__file__).resolve().parents[1] / "data" / "reference-fmus"


@pytest.mark.parametrize("version", ["fmi2", "fmi3"])
def test_fast_calls_step_as_the_general_calls_do(version):
    n, h = 200, 1e-2
    fast_unit = FmuCoSimulationUnit("fast", DATA / version / "VanDerPol.fmu")
    slow_unit = FmuCoSimulationUnit("slow", DATA / version / "VanDerPol.fmu")
    fast_unit.initialize(0.0)
    slow_unit.initialize(0.0)
    rows = np.full((n, fast_unit.n_outputs + 1), np.nan)
    sl = slice(1, 1 + fast_unit.n_outputs)  # a slice of the row, as in the master's block
    step = fast_unit.fast_step(rows, sl)
    assert step is not None
    assert fast_unit.fast_step(rows[:, ::2], slice(0, 1)) is None  # not a contiguous row block
    want = np.empty((n, slow_unit.n_outputs))
    for k in range(n):
        step(k * h, h, k)
        slow_unit.step(k * h, h)
        want[k] = slow_unit.outputs()
    np.testing.assert_array_equal(rows[:, sl], want)
    assert np.isnan(rows[:, 0]).all()  # nothing written outside the unit's slice
    assert fast_unit.t == slow_unit.t == (n - 1) * h + h and fast_unit.stats.steps == n
    assert np.ptp(want[:, 0]) > 0.1  # the oscillator moved: a real comparison
    fast_unit.close()
    slow_unit.close()
