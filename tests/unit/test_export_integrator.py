"""The integrator embedded in the co-simulation FMUs (templates/cosim_core.h) on a linear test
system with a closed-form solution: a stiff first-order lag (time constant 10 us, 500 times below
the macro step) and an undamped 50 Hz oscillator.  The tolerance the importer gives is both the relative and the
absolute tolerance of the step control."""

from __future__ import annotations

import math

import casadi as ca
import fmpy
import numpy as np
import pytest

from cosim.errors import CosimError
from cosim.export import fmus

LAMBDA = 1e5  # [1/s] stiff lag rate
OMEGA = 2 * math.pi * 50  # [rad/s]
STEP = 5e-3  # macro step [s]: large, so that the tolerance, not the macro step, sets the internal step
STOP = 0.04  # [s]: two periods


@pytest.fixture(scope="module")
def linear_fmu() -> fmus.ExportBlock:
    x, u, p = ca.SX.sym("x", 3), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    xdot = ca.vertcat(-LAMBDA * (x[0] - u[0]), x[2], -(p[0] ** 2) * x[1])
    f = ca.Function("linear_test", [x, u, p], [xdot, x], ["x", "u", "p"], ["xdot", "y"])
    sv = fmus.ScalarVar
    return fmus.ExportBlock(
        name="linear_test",
        function=f,
        states=(sv("lag", "1", start=0.0), sv("q", "m", start=0.5), sv("qd", "m/s", start=0.0)),
        inputs=(sv("target", "1", start=1.0),),
        params=(sv("omega", "rad/s", start=OMEGA),),
        outputs=(sv("lag_out", "1"), sv("q_out", "m"), sv("qd_out", "m/s")),
    )


@pytest.mark.parametrize("kind", ["cs3", "cs2"])
def test_error_against_closed_form_is_within_the_tolerance_and_falls_with_it(
    linear_fmu: fmus.ExportBlock, kind: str
) -> None:
    path, _ = fmus.export_block(linear_fmu, kind, stop_time=STOP, step=STEP)  # type: ignore[arg-type]
    errors, steps = [], []
    for rtol in (1e-5, 1e-8):
        res = fmpy.simulate_fmu(
            str(path),
            stop_time=STOP,
            output_interval=STEP,
            relative_tolerance=rtol,
            output=["lag_out", "q_out", "cosim_internal_steps"],
        )
        t = res["time"]
        lag = 1.0 - np.exp(-LAMBDA * t)
        q = 0.5 * np.cos(OMEGA * t)
        err_lag = float(np.max(np.abs(res["lag_out"][1:] - lag[1:])))
        err_q = float(np.max(np.abs(res["q_out"] - q))) / 0.5
        # the tolerance is per internal step; the global error over the run is a few tens of it
        assert err_lag <= 50 * rtol  # L-stable: steps far longer than the lag's time constant
        assert err_q <= 50 * rtol  # two periods at 50 Hz
        errors.append(max(err_lag, err_q))
        steps.append(float(res["cosim_internal_steps"][-1]))
    assert errors[1] < errors[0] / 100  # tightening the tolerance 10^4 x buys accuracy ...
    assert steps[1] > steps[0]  # ... with more internal steps


def test_an_unknown_kind_is_a_one_line_error(linear_fmu: fmus.ExportBlock) -> None:
    with pytest.raises(CosimError, match="unknown FMU kind 'cs1' \\(expected cs3, cs2, me2\\)"):
        fmus.export_block(linear_fmu, "cs1")  # type: ignore[arg-type]
