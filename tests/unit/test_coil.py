"""Coil circuit: analytic current rise, thermal steady state, moment law symmetry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cosim_models import T_REF
from cosim_models.coil import resistance
from cosim_models.magnetics import electromagnet_moment, remanent_magnetisation

from cosim.adapters import FmuModelExchangeUnit

VOLTAGE = 12.0  # [V]


def _unit(built, rtol: float) -> FmuModelExchangeUnit:  # type: ignore[no-untyped-def]
    # exact parameter values (see test_fmu_vs_casadi for the start-value precision issue)
    unit = FmuModelExchangeUnit("coil", built.path, parameters=built.parameters, rtol=rtol)
    unit.initialize(0.0)
    return unit


@pytest.mark.slow
def test_isothermal_current_rise_matches_rl_solution(coil_isothermal_fmu, coil_values) -> None:  # type: ignore[no-untyped-def]
    """i(t) = V/R (1 - exp(-t R/L)) with R = R(T_amb), from i(0) = 0."""
    p = coil_values
    R = resistance(p["T_amb"], p["R20"], p["alpha"])
    tau = p["L"] / R
    unit = _unit(coil_isothermal_fmu, rtol=1e-9)
    try:
        np.testing.assert_array_equal(unit.states, [0.0])
        unit.set_inputs(np.array([VOLTAGE]))
        h = tau / 25.0
        checked = 0
        for k in range(250):  # 10 time constants in 250 macro steps
            unit.step(k * h, h)
            t = (k + 1) * h
            exact = VOLTAGE / R * (1.0 - math.exp(-t / tau))
            current = unit.outputs()[0]
            assert unit.states[0] == current
            if t >= 0.2 * tau:
                assert current == pytest.approx(exact, rel=1e-6), f"t = {t:.6g} s"
                checked += 1
        assert checked > 200
        # outputs of the isothermal variant: winding held at T_amb
        y = dict(zip(unit.output_names(), unit.outputs(), strict=True))
        assert y["temperature"] == p["T_amb"]
        assert y["resistance"] == pytest.approx(R, rel=1e-15)
        assert y["power"] == pytest.approx(R * y["current"] ** 2, rel=1e-14)
    finally:
        unit.close()


@pytest.mark.slow
def test_thermal_steady_state_matches_hand_solution(coil_thermal_fmu, coil_values) -> None:  # type: ignore[no-untyped-def]
    """At steady state under voltage drive: i = V/R(T), T = T_amb + R_th V²/R(T).

    With ΔT = T - T_amb and R(T) = b + a ΔT (a = R20 α, b = R(T_amb)):
    a ΔT² + b ΔT - R_th V² = 0, the positive root.
    """
    p = coil_values
    a = p["R20"] * p["alpha"]
    b = resistance(p["T_amb"], p["R20"], p["alpha"])
    c = -p["R_th"] * VOLTAGE**2
    rise = (-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a)
    assert rise > 10.0  # the test is only meaningful if the coil heats up noticeably

    unit = _unit(coil_thermal_fmu, rtol=1e-9)
    try:
        np.testing.assert_array_equal(unit.states, [0.0, p["T_amb"]])
        unit.set_inputs(np.array([VOLTAGE]))
        tau_th = p["C_th"] * p["R_th"]
        steps = 200
        h = 20.0 * tau_th / steps
        for k in range(steps):
            unit.step(k * h, h)
        i, T = unit.states
        y = dict(zip(unit.output_names(), unit.outputs(), strict=True))
    finally:
        unit.close()
    assert T - p["T_amb"] == pytest.approx(rise, rel=1e-6)
    R_ss = b + a * rise
    assert R_ss == pytest.approx(resistance(T, p["R20"], p["alpha"]), rel=1e-6)
    assert i == pytest.approx(VOLTAGE / R_ss, rel=1e-6)
    assert y["power"] == pytest.approx(VOLTAGE**2 / R_ss, rel=1e-6)
    assert y["temperature_margin"] == pytest.approx(p["T_limit"] - T, rel=1e-12)


def _moment_args(p: dict[str, float]) -> tuple[float, ...]:
    return (p["turns"], p["area"], p["core_remanence"], p["core_volume"], p["core_current_scale"])


def _core_term(i, p):  # type: ignore[no-untyped-def]
    return electromagnet_moment(i, *_moment_args(p)) - p["turns"] * i * p["area"]


def test_moment_is_exactly_odd_in_the_current(coil_values) -> None:  # type: ignore[no-untyped-def]
    p = coil_values
    rng = np.random.default_rng(3)
    currents = np.concatenate([rng.uniform(-1.0, 1.0, 50), [1e-9, 1e-3, 0.05, 0.41, 2.0]])
    m_pos = electromagnet_moment(currents, *_moment_args(p))
    m_neg = electromagnet_moment(-currents, *_moment_args(p))
    np.testing.assert_allclose(m_neg, -m_pos, rtol=1e-15, atol=0.0)
    for i in (0.01, 0.2, 0.41):  # python floats, not only arrays
        assert electromagnet_moment(-i, *_moment_args(p)) == pytest.approx(
            -electromagnet_moment(i, *_moment_args(p)), rel=1e-15, abs=0.0
        )


def test_core_term_follows_the_sign_of_the_current_and_vanishes_at_zero(coil_values) -> None:  # type: ignore[no-untyped-def]
    p = coil_values
    assert electromagnet_moment(0.0, *_moment_args(p)) == 0.0
    assert _core_term(0.0, p) == 0.0
    currents = np.array([1e-6, 1e-3, 0.01, 0.05, 0.2, 0.41, 1.0])
    core_pos = _core_term(currents, p)
    core_neg = _core_term(-currents, p)
    assert np.all(core_pos > 0.0)
    assert np.all(core_neg < 0.0)
    np.testing.assert_allclose(core_neg, -core_pos, rtol=1e-12, atol=0.0)
    # the core saturates at M_r V_core and reaches tanh(1) of it at i = i_ref
    full = remanent_magnetisation(p["core_remanence"]) * p["core_volume"]
    assert _core_term(p["core_current_scale"], p) == pytest.approx(math.tanh(1.0) * full, rel=1e-12)
    assert _core_term(50 * p["core_current_scale"], p) == pytest.approx(full, rel=1e-12)


def test_resistance_law_reference_point(coil_values) -> None:  # type: ignore[no-untyped-def]
    p = coil_values
    assert resistance(T_REF, p["R20"], p["alpha"]) == p["R20"]
    assert resistance(T_REF + 100.0, p["R20"], p["alpha"]) == pytest.approx(
        p["R20"] * (1 + 100.0 * p["alpha"]), rel=1e-15
    )
