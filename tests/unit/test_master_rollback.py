"""Rollback restores every unit exactly: repeat a step and compare bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.core.algorithms import InputPolynomial
from cosim.master import Master, MasterSettings


@pytest.fixture(scope="module")
def assembly():
    a = builder.assemble(scene_mod.load("guidance"))
    yield a
    for u in a.units:
        u.close()


@pytest.mark.parametrize("name", ["finger", "coil"])
def test_model_exchange_unit_repeats_a_step_bit_for_bit(assembly, name):
    unit = next(u for u in assembly.units if u.name == name)
    unit.initialize(0.0)
    rng = np.random.default_rng(3)
    u0 = np.array([1e4] + [0.0] * (unit.n_inputs - 1)) if name == "finger" else np.array([10.25])
    unit.set_inputs(u0)
    unit.step(0.0, 1e-3)
    saved = unit.save_state()
    # a time-varying input over the repeated step (the extrapolation polynomials)
    ends = u0 + rng.normal(size=unit.n_inputs) * 0.1
    poly = InputPolynomial.through(1e-3, 5e-4, np.array([1.0, 0.0]), np.vstack([ends, u0]))
    unit.set_input_polynomial(poly)
    unit.step(1e-3, 5e-4)
    first, x_first = unit.outputs(), unit.states.copy()
    unit.set_inputs(u0 * 3)
    unit.step(1.5e-3, 2e-3)  # go elsewhere
    unit.restore_state(saved)
    unit.set_input_polynomial(poly)
    unit.step(1e-3, 5e-4)
    np.testing.assert_array_equal(unit.outputs(), first)
    np.testing.assert_array_equal(unit.states, x_first)


@pytest.mark.parametrize("history", [False, True])
def test_master_step_repeated_after_rollback_is_bit_identical(assembly, history):
    # with cvode_history the first try continues CVODE's history and the repeat restarts it
    # (a rollback always restarts): the same step to CVODE's tolerance, not bit for bit
    settings = MasterSettings(
        algorithm="gauss-seidel",
        step=5e-4,
        stop_time=0.01,
        order=("coil", "finger"),
        extrapolation=1,
        cvode_history=history,
    )
    master = Master(assembly.units, assembly.connections, settings, assembly.fixed_inputs)
    master.start()
    for k in range(4):  # some history for the extrapolation
        master._accept((k + 1) * 5e-4, 5e-4, master._advance(k * 5e-4, 5e-4))
    saved = master._save()
    t = 4 * 5e-4
    first = master._advance(t, 5e-4)
    out_first = master._outputs_vector()
    master._restore(saved)
    second = master._advance(t, 5e-4)
    if history:  # two integrations of one step at the units' rtol 1e-6 (a local tolerance): within
        # 2e-4 of each output's size during the coil's 2 ms current transient (measured 5.6e-5)
        scale = np.maximum(np.abs(out_first), 1e-3)
        assert np.max(np.abs(master._outputs_vector() - out_first) / scale) < 2e-4
        return
    np.testing.assert_array_equal(second.Y, first.Y)
    np.testing.assert_array_equal(second.U, first.U)
    np.testing.assert_array_equal(master._outputs_vector(), out_first)
