"""The exported FMUs evaluate exactly the CasADi block function they were built from.

For random, physically sensible states and inputs the FMU's state derivatives
(``fmi3GetContinuousStateDerivatives``) and outputs must agree with
``block.function(x, u, p)`` evaluated by CasADi directly, to 1e-10 relative.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from fmpy import read_model_description

from cosim.units import FmuModelExchangeUnit

pytestmark = pytest.mark.slow

N_SAMPLES = 10
RTOL = 1e-10
ATOL = 1e-12  # times the magnitude of the reference vector


def _reference(block, x, u, p):  # type: ignore[no-untyped-def]
    xdot, y = block.function(ca.DM(x), ca.DM(u), ca.DM(p))
    return np.asarray(xdot.full()).reshape(-1), np.asarray(y.full()).reshape(-1)


def _assert_close(got: np.ndarray, ref: np.ndarray, what: str) -> None:
    scale = max(float(np.max(np.abs(ref))), 1.0)
    np.testing.assert_allclose(got, ref, rtol=RTOL, atol=ATOL * scale, err_msg=what)


def _coil_sample(rng: np.random.Generator, thermal: bool) -> tuple[np.ndarray, np.ndarray]:
    x = [rng.uniform(-0.5, 0.5)] + ([rng.uniform(290.0, 400.0)] if thermal else [])
    u = [rng.uniform(-15.0, 15.0)]  # drive voltage [V]
    return np.array(x), np.array(u)


def _finger_sample(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.concatenate([rng.uniform(-0.3, 0.3, 2 * n), rng.uniform(-1.0, 1.0, 2 * n)])
    u = np.concatenate(
        [
            [rng.uniform(0.0, 20e3)],  # pressure [Pa]
            rng.uniform(-1.0, 1.0, 3),  # tip force [N]
            rng.uniform(-0.02, 0.02, 3),  # tip torque [N.m]
        ]
    )
    return x, u


def _check_unit_against_block(built, parameters, p, sample, seed: int) -> None:  # type: ignore[no-untyped-def]
    block = built.block
    unit = FmuModelExchangeUnit("dut", built.path, parameters=parameters)
    unit.initialize(0.0)
    try:
        assert unit.state_names == block.names("states")
        assert unit.output_names() == block.names("outputs")
        assert unit.n_inputs == len(block.inputs)
        rng = np.random.default_rng(seed)
        for k in range(N_SAMPLES):
            x, u = sample(rng)
            unit.set_states(x)
            unit.set_inputs(u)
            xdot_ref, y_ref = _reference(block, x, u, p)
            _assert_close(unit.derivatives(), xdot_ref, f"{block.name}: derivatives, sample {k}")
            _assert_close(unit.outputs(), y_ref, f"{block.name}: outputs, sample {k}")
            np.testing.assert_array_equal(unit.states, x)
    finally:
        unit.close()


@pytest.fixture(params=["coil", "coil_isothermal", "finger"])
def case(request, coil_thermal_fmu, coil_isothermal_fmu, finger_fmu, finger_segments):  # type: ignore[no-untyped-def]
    if request.param == "coil":
        return coil_thermal_fmu, lambda rng: _coil_sample(rng, thermal=True)
    if request.param == "coil_isothermal":
        return coil_isothermal_fmu, lambda rng: _coil_sample(rng, thermal=False)
    return finger_fmu, lambda rng: _finger_sample(rng, finger_segments)


def test_fmu_matches_casadi_function(case) -> None:  # type: ignore[no-untyped-def]
    """Derivatives and outputs with the block's exact parameter values set on the unit."""
    built, sample = case
    _check_unit_against_block(built, built.parameters, built.block.p0, sample, seed=1234)


def test_fmu_matches_casadi_function_with_tuned_parameters(
    finger_fmu, finger_segments, make_finger_values
) -> None:  # type: ignore[no-untyped-def]
    """The tunable parameters reach the FMU equations: a rotated, offset base, tilted
    gravity and magnet axis, other stiffnesses, set at run time on the cached FMU."""
    values = make_finger_values(
        base=(0.012, -0.034, 0.056),
        base_yaw=0.7,
        gravity=(1.3, -2.1, -9.3),
        axis_local=(0.3, -0.2, -1.0),
        tip_mass=0.0123,
    )
    values.update(k_flex=0.21, k_lat=0.77, d_flex=3.3e-3, d_lat=6.1e-3, bend_per_pressure=1.7e-5)
    names = finger_fmu.block.names("params")
    p = [values[name] for name in names]
    parameters = dict(zip(names, p, strict=True))
    assert parameters != finger_fmu.parameters
    _check_unit_against_block(
        finger_fmu, parameters, p, lambda rng: _finger_sample(rng, finger_segments), seed=99
    )


# Regression: CasADi's DaeBuilder.export_fmu prints start values with 6 significant
# digits (bend_per_pressure = 1.3089969389957472e-05 became 1.309e-05, tip_mass
# 0.052000000000000005 became 0.052), and a unit created without parameter overrides
# uses those start values; cosim.assembly.build must restore them exactly.
_CASES = ["coil", "coil_isothermal", "finger"]


def _default_case(request, name):  # type: ignore[no-untyped-def]
    return request.getfixturevalue(
        {"coil": "coil_thermal_fmu", "coil_isothermal": "coil_isothermal_fmu"}.get(name, "finger_fmu")
    )


@pytest.mark.parametrize("name", _CASES)
def test_fmu_start_values_are_the_block_values(request, name: str) -> None:
    """The FMU's parameter and state start values are the block's values to the last bit
    (the build is cached by a hash of the exact values, so the FMU must carry exactly those)."""
    built = _default_case(request, name)
    md = read_model_description(str(built.path))
    start = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    assert start == built.parameters
    states = {v.name: float(v.start) for v in md.modelVariables if v.name in built.block.names("states")}
    assert states == dict(zip(built.block.names("states"), built.block.x0, strict=True))


@pytest.mark.parametrize("name", _CASES)
def test_fmu_with_default_parameters_matches_casadi_function(
    request, name: str, finger_segments: int
) -> None:
    """A unit created without parameter overrides evaluates the block with ``block.p0``."""
    built = _default_case(request, name)
    if name == "finger":
        sample = lambda rng: _finger_sample(rng, finger_segments)  # noqa: E731
    else:
        sample = lambda rng: _coil_sample(rng, thermal=name == "coil")  # noqa: E731
    _check_unit_against_block(built, None, built.block.p0, sample, seed=7)
