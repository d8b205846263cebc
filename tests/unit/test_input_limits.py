"""Reliability limits: the coupling error estimate of fixed-step runs, coupled time scales, input limits.

The estimate is checked on the split oscillator (cosim.verification.linear; analytic solution):
its ratio between two steps is the local order of the coupling, the sampled double steps leave
the ordinary steps bit-identical, and a run at the step it proposes meets the tolerance.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

from cosim.config import timescales
from cosim.core import limits, quantities
from cosim.errors import CosimError, InputError
from cosim.master import MasterSettings
from cosim.verification import linear

OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi)


def _run(h: float, k: int = 0, **kw: float) -> linear.Result:
    return linear.simulate(
        OSC, MasterSettings(algorithm="gauss-seidel", step=h, stop_time=0.5, extrapolation=k, **kw)
    )


@pytest.mark.parametrize("k", [0, 1])
def test_estimate_scales_with_the_local_order_of_the_coupling(k: int) -> None:
    """Halving the step divides the estimated local error by 2^(k+2) (local order k + 2)."""
    e1 = _run(0.01, k).stats["coupling_error_estimate"]
    e2 = _run(0.005, k).stats["coupling_error_estimate"]
    ratio = e1 / e2
    assert 2 ** (k + 2) / 1.6 < ratio < 2 ** (k + 2) * 1.6, ratio


def test_sampled_double_steps_leave_the_run_bit_identical() -> None:
    with_estimate = _run(0.01)
    without = _run(0.01, error_samples=0)
    assert without.stats.get("coupling_error_samples", 0) == 0
    assert with_estimate.stats["coupling_error_samples"] == 25  # 50 steps: a pair in every 2
    for key, values in without.outputs.items():
        np.testing.assert_array_equal(with_estimate.outputs[key], values)


def test_inaccurate_run_names_a_step_that_meets_the_tolerance() -> None:
    tol = 1e-4
    coarse = _run(0.02, accuracy=tol)
    assert coarse.status == "inaccurate", coarse.message
    proposed = coarse.stats["coupling_error_step"]
    assert f"{proposed:.3g} s" in coarse.message
    assert proposed < 0.02
    fine = _run(0.02 / 2 ** math.ceil(math.log2(0.02 / proposed)), accuracy=tol)
    assert fine.status == "ok", fine.message
    assert fine.stats["coupling_error_estimate"] <= tol


def test_estimate_is_the_size_of_the_error_made_per_step() -> None:
    """Against the analytic solution: the estimate (normalised by the port peaks, which are ~1
    here) is 1 to 5 times the global error divided by the number of steps (measured: 2.8 at
    h = 10 ms and 5 ms), i.e. a per-step error, not an accumulated one."""
    for h in (0.01, 0.005):
        r = _run(h)
        per_step = linear.error(OSC, r) / round(0.5 / h)
        assert 1.0 < r.stats["coupling_error_estimate"] / per_step < 5.0


def test_contact_time_scale_is_sqrt_m_over_k() -> None:
    parts = {
        "finger": {"type": "finger"},
        "coil": {"type": "coil", "mount": "finger"},
        "target": {"type": "permanent_magnet", "mount": ""},
        "magnetics": {"type": "magnetics", "elements": ["coil", "target"], "contact_stiffness": 2e4},
    }
    values = {"coil": {"mass": 0.052, "L": 0.05, "R20": 25.0}, "target": {"mass": 0.003}}
    scales = timescales.coupled(parts, [], values)
    assert len(scales) == 1  # the coil's inputs are not connected: its L/R is no coupled scale
    assert scales[0].seconds == pytest.approx(math.sqrt(0.052 / 2e4), rel=1e-12)
    assert timescales.check_step(3e-3, scales) == ""  # omega h = 1.86: stable (the estimate judges it)
    assert "sqrt(m/k)" in timescales.check_step(3.3e-3, scales)  # omega h = 2.05
    fed = timescales.coupled(parts, [("x", "v", "coil", "voltage")], values)
    assert [s.seconds for s in fed] == pytest.approx([math.sqrt(0.052 / 2e4), 0.05 / 25.0])


def test_input_files_must_be_regular_and_small(tmp_path) -> None:
    fifo = tmp_path / "p.toml"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        limits.read_text(fifo)
    with pytest.raises(InputError, match="directory"):
        limits.read_text(tmp_path)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (limits.MAX_INPUT_BYTES + 1))
    with pytest.raises(InputError, match="larger than the limit"):
        limits.read_text(big)
    binary = tmp_path / "b.toml"
    binary.write_bytes(bytes([0xFF, 0xFE, 0x00]))
    with pytest.raises(InputError, match="UTF-8"):
        limits.read_text(binary)


def test_toml_depth_and_finiteness() -> None:
    with pytest.raises(InputError, match="nested deeper"):
        limits.parse_toml("x = " + "[" * 40 + "]" * 40, "f.toml")
    limits.parse_toml("x = " + "[" * 10 + "]" * 10, "f.toml")
    with pytest.raises(InputError, match=r"x\.y: expected a finite number"):
        limits.parse_toml("[x]\ny = nan", "f.toml")
    with pytest.raises(InputError, match="float range"):
        limits.check_finite("f", "k", 10**400)


def test_magnitude_limits_by_dimension() -> None:
    volt = quantities.parse("V").dims
    limits.check_magnitude("f", "v", 1e3, volt, "V")
    with pytest.raises(InputError, match="magnitude limit"):
        limits.check_magnitude("f", "v", 1e6, volt, "V")
    with pytest.raises(quantities.UnitError, match="exponent"):
        quantities.parse("kV^400/kV^400")


def test_step_and_case_bounds() -> None:
    limits.check_steps(1e6, False)
    with pytest.raises(CosimError, match="--allow-large"):
        limits.check_steps(6e11, False)
    limits.check_steps(6e11, True)
    with pytest.raises(CosimError, match="no finite number"):
        limits.check_steps(math.inf, True)
    with pytest.raises(InputError, match="100000000 cases"):
        limits.check_cases(10**8, "s.toml", False)


def test_study_case_keeps_internal_errors_apart_with_their_traceback(monkeypatch) -> None:
    from cosim_models import SCENES_DIR

    from cosim import api
    from cosim.study import runner

    path = SCENES_DIR / "guidance.toml"
    spec = runner.CaseSpec(0, path.read_text(), str(path), {}, None, None, 0.01, ("final_gap",), (), ())

    def bug(*args: object, **kwargs: object) -> None:
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(api, "run", bug)
    rec = runner.run_case(spec)
    assert rec["status"] == "error"
    first, *trace = rec["message"].splitlines()
    assert first == "internal error: ZeroDivisionError: float division by zero"
    assert trace[0].startswith("Traceback") and "in bug" in rec["message"]

    def bad_input(*args: object, **kwargs: object) -> None:
        raise InputError("s.toml", "parts.coil.voltage", "expected a finite number")

    monkeypatch.setattr(api, "run", bad_input)
    rec = runner.run_case(spec)
    assert rec["status"] == "failed"
    assert rec["message"] == "s.toml: parts.coil.voltage: expected a finite number"
