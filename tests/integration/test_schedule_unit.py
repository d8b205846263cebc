"""The schedule unit replays a piecewise-constant voltage exactly through the co-simulation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from cosim.assembly import builder
from cosim.config import scene
from cosim.errors import CosimError
from cosim.schedule.replay import ScheduleUnit, attach_schedule

NODES = np.array([0.0, 0.005, 0.010, 0.020])  # [s]
VOLTS = np.array([1.0, 3.0, -2.0])  # [V]
STEP = 5e-4  # [s]


def _schedule() -> xr.Dataset:
    return xr.Dataset(
        {"interval_voltage": ("interval", VOLTS, {"units": "V", "long_name": "voltage"})},
        coords={"node_time": ("node", NODES, {"units": "s", "long_name": "nodes"})},
        attrs={"coil": "coil", "problem": "long_hold", "settings": "{}"},
    )


def _coil_only(algorithm: str, order: str = '"coil"') -> scene.Scene:
    """The long-hold scene with an isothermal coil (constant R: the current is analytic)."""
    return scene.load(
        "long_hold",
        {
            "parts.coil.thermal": False,
            "scene.stop_time": "0.03 s",
            "master.step": "0.5 ms",
            "master.algorithm": algorithm,
            "master.rtol": 1e-10,
            "schedule.horizon": "0.03 s",
            "schedule.ramp": "0.001 s",
        },
    )


def test_value_is_right_continuous_and_held_outside():
    u = ScheduleUnit("s", NODES, VOLTS)
    k = np.arange(41)
    t = 0.0 + k * STEP  # the master's time grid, t0 + k h (not accumulated)
    got = np.array([u.value(float(x)) for x in t])
    want = np.where(t < 0.005 - 1e-12, 1.0, np.where(t < 0.010 - 1e-12, 3.0, -2.0))
    assert np.array_equal(got, want)
    assert u.value(-1.0) == 1.0 and u.value(1.0) == -2.0  # before t0 / after the last node
    u.initialize(0.0)
    u.step(0.0045, STEP)
    saved = u.save_state()
    assert u.outputs()[0] == 3.0  # at 5 ms the second interval starts
    u.step(0.005, 0.01)
    assert u.outputs()[0] == -2.0
    u.restore_state(saved)
    assert u.outputs()[0] == 3.0


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_replayed_current_matches_the_analytic_solution(algorithm):
    """L di/dt = V - R i with piecewise-constant V: i is exponential on each interval.  A schedule
    shifted by one macro step would be off by ~ΔV/R (1 - exp(-h R/L)) ≈ 0.02 A here."""
    sc = _coil_only(algorithm)
    asm = builder.assemble(sc)
    asm.settings.order = ("schedule", "coil")  # attach_schedule must still put itself last
    attach_schedule(asm, _schedule(), "coil")
    assert asm.settings.order == ("coil",)
    res = builder.simulate(asm)
    t = res.time
    i = res.outputs["coil.current"][:, 0]
    p = asm.parameter_sets["coil"].values
    R, L = p["R20"] * (1 + p["alpha"] * (p["T_amb"] - 293.15)), p["L"]
    exact = np.zeros_like(t)
    i0 = 0.0
    for k, V in enumerate(VOLTS):
        t0, t1 = NODES[k], NODES[k + 1] if k + 1 < len(VOLTS) else math.inf
        m = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
        exact[m] = V / R + (i0 - V / R) * np.exp(-(t[m] - t0) * R / L)
        if math.isfinite(t1):
            i0 = V / R + (i0 - V / R) * math.exp(-(t1 - t0) * R / L)
    assert np.max(np.abs(i - exact)) < 1e-7  # [A]: CVODE at rtol 1e-10 on currents of 0.1 A
    assert np.allclose(
        res.outputs["schedule.voltage"][:, 0], [ScheduleUnit("s", NODES, VOLTS).value(x) for x in t]
    )


def test_misaligned_grid_and_iterated_coupling_are_refused():
    asm = builder.assemble(_coil_only("gauss-seidel"))
    bad = _schedule().assign_coords(node_time=("node", NODES + 1e-4))
    with pytest.raises(CosimError, match="not a communication point"):
        attach_schedule(asm, bad, "coil")
    asm = builder.assemble(_coil_only("gauss-seidel-iterated"))
    with pytest.raises(CosimError, match="jacobi, gauss-seidel or auto"):
        attach_schedule(asm, _schedule(), "coil")
