"""Coil circuit: analytic current rise, thermal steady state, moment law symmetry, current driver."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cosim_models import T_REF
from cosim_models.coil import block as coil_model_block
from cosim_models.coil import driven_block, resistance
from cosim_models.magnetics import electromagnet_moment, remanent_magnetisation

from cosim.units import FmuModelExchangeUnit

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


# ------------------------------------------------------------------ current-controlled driver (docs/physics.md, "Current-controlled driver")

I_REF = 0.41  # [A], the paper's constant current


def _driven_unit(values: dict[str, float], bandwidth: float, v_max: float, thermal: bool):  # type: ignore[no-untyped-def]
    """The current-driven coil FMU (built from neutral driver values, as the scenes do) with the
    driver parameters set at instantiation."""
    from cosim.assembly import build
    from cosim.parts.coil import DRIVER_FMU_VALUES

    fmu_block = driven_block({**values, **DRIVER_FMU_VALUES}, thermal=thermal)
    block = driven_block({**values, "driver_bandwidth": bandwidth, "voltage_max": v_max}, thermal=thermal)
    unit = FmuModelExchangeUnit(
        "coil",
        build.build(fmu_block).path,
        parameters=dict(zip(block.names("params"), block.p0, strict=True)),
        rtol=1e-9,
    )
    unit.initialize(0.0)
    return unit


def test_driver_step_response_is_the_first_order_lag(coil_values) -> None:  # type: ignore[no-untyped-def]
    """Unsaturated (V_max far above the command L ω_c i_ref), the feedback-linearising driver makes
    L di/dt = L ω_c (i_ref - i) exactly: i(t) = i_ref (1 - exp(-ω_c t)), whatever R and L."""
    p = coil_values
    omega = 2000.0  # [rad/s]
    v_max = 1000.0  # [V]
    assert p["L"] * omega * I_REF < 0.1 * v_max  # never saturated
    unit = _driven_unit(p, omega, v_max, thermal=False)
    try:
        assert list(unit.inputs) == ["current_setpoint"]
        unit.set_inputs(np.array([I_REF]))
        h = 0.1 / omega
        worst = 0.0
        for k in range(100):  # 10 closed-loop time constants
            unit.step(k * h, h)
            t = (k + 1) * h
            y = dict(zip(unit.output_names(), unit.outputs(), strict=True))
            exact = I_REF * (1.0 - math.exp(-omega * t))
            worst = max(worst, abs(y["current"] - exact) / I_REF)
            # the applied voltage is the command R i + L ω_c (i_ref - i)
            R = resistance(p["T_amb"], p["R20"], p["alpha"])
            command = R * y["current"] + p["L"] * omega * (I_REF - y["current"])
            assert y["voltage"] == pytest.approx(command, rel=1e-12)
    finally:
        unit.close()
    assert worst < 1e-6


def test_saturated_driver_applies_the_ceiling(coil_values) -> None:  # type: ignore[no-untyped-def]
    """V_max below R(T_amb) i_ref: the driver stays on its ceiling, so the coil is an RL circuit
    at V_max: di/dt(0) = V_max / L, i(t) = V_max/R (1 - exp(-t R/L)), the voltage output V_max."""
    p = coil_values
    omega, v_max = 6283.0, 5.0
    R = resistance(p["T_amb"], p["R20"], p["alpha"])
    assert v_max < R * I_REF
    # the block's derivative at i = 0 and mid-rise: (V_max - R i) / L
    blk = driven_block({**p, "driver_bandwidth": omega, "voltage_max": v_max}, thermal=False)
    for i in (0.0, 0.1):
        xdot, y = blk.function([i], [I_REF], blk.p0)
        assert float(xdot[0]) == pytest.approx((v_max - R * i) / p["L"], rel=1e-14)
        assert float(y[blk.names("outputs").index("voltage")]) == v_max
    # negative set-point: the floor -V_max
    xdot, y = blk.function([0.0], [-I_REF], blk.p0)
    assert float(xdot[0]) == pytest.approx(-v_max / p["L"], rel=1e-14)
    tau = p["L"] / R
    unit = _driven_unit(p, omega, v_max, thermal=False)
    try:
        unit.set_inputs(np.array([I_REF]))
        h = tau / 20.0
        for k in range(200):  # 10 RL time constants, saturated throughout
            unit.step(k * h, h)
            t = (k + 1) * h
            y = dict(zip(unit.output_names(), unit.outputs(), strict=True))
            assert y["current"] == pytest.approx(v_max / R * (1.0 - math.exp(-t / tau)), rel=1e-6)
            assert y["voltage"] == v_max
    finally:
        unit.close()


def test_driven_thermal_block_holds_the_current_and_heats_by_r_i_squared(coil_values) -> None:  # type: ignore[no-untyped-def]
    """At i = i_ref (unsaturated) the thermal driven block has di/dt = 0 and
    C_th dT/dt = R(T) i_ref² - (T - T_amb)/R_th; its outputs extend the voltage coil's."""
    p = coil_values
    blk = driven_block({**p, "driver_bandwidth": 1000.0, "voltage_max": 30.0}, thermal=True)
    plain = coil_model_block(p)
    assert blk.names("outputs") == [*plain.names("outputs"), "voltage"]
    assert blk.name == "coil_current_driven" and blk.name != plain.name
    T = p["T_amb"] + 50.0
    xdot, y = blk.function([I_REF, T], [I_REF], blk.p0)
    R = resistance(T, p["R20"], p["alpha"])
    assert float(xdot[0]) == pytest.approx(0.0, abs=1e-12)
    assert float(xdot[1]) == pytest.approx((R * I_REF**2 - 50.0 / p["R_th"]) / p["C_th"], rel=1e-14)
    assert float(y[blk.names("outputs").index("voltage")]) == pytest.approx(R * I_REF, rel=1e-14)
