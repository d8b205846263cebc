"""Co-simulation FMUs (FMI 2.0 by pythonfmu, FMI 3.0 by pythonfmu3) stepped with doStep, coupled with our FMUs.

Unit b of the split oscillator (cosim.verification.linear) is replaced by a co-simulation FMU whose
doStep advances the exact solution of x' = a x + b u for the input held over the step
(cosim_models.testsystems.cs_slave_source); unit a stays the CasADi-built model-exchange FMU.
"""

from __future__ import annotations

import numpy as np
import pytest
from cosim_models import testsystems

from cosim.errors import CosimError
from cosim.master import MasterSettings
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.verification import linear

OSC = linear.Oscillator(lam=0.5, omega=2 * np.pi, x10=1.0, x20=0.3)


@pytest.fixture(scope="module", params=["2.0", "3.0"])
def cs_fmu(request, tmp_path_factory):
    version = request.param
    builder = pytest.importorskip("pythonfmu.builder" if version == "2.0" else "pythonfmu3.builder")
    name = f"first_order_cs{version[0]}"  # one module name per FMU: the slaves share this process
    tmp = tmp_path_factory.mktemp(name)
    script = tmp / f"{name}.py"
    script.write_text(testsystems.cs_slave_source(version, name))
    state = "canGetAndSetFMUstate" if version == "2.0" else "canGetAndSetFMUState"
    path = builder.FmuBuilder.build_FMU(script, dest=tmp, **{state: True})
    return version, path


def _b(path) -> FmuCoSimulationUnit:
    pb = testsystems.oscillator_parameters(OSC.lam, OSC.omega)[1]
    return FmuCoSimulationUnit("b", path, {**pb, "x0": OSC.x20})


def test_cs_unit_reads_its_fmi_version_ports_and_rollback_capability(cs_fmu):
    version, path = cs_fmu
    b = _b(path)
    assert b.fmi_version == version and b.can_rollback
    assert list(b.inputs) == ["u"] and list(b.outputs_) == ["y"]


def test_coupled_with_a_model_exchange_fmu_it_gives_the_same_jacobi_result(cs_fmu):
    # the CS unit's doStep is the exact step map of the ME unit for a held input, so with
    # zero-order hold both runs compute the same sequence, up to the ME unit's integrator error
    # (CVODE at rtol 1e-10, restarted at each of the 100 macro steps)
    _, path = cs_fmu
    st = MasterSettings(algorithm="jacobi", step=0.01, stop_time=1.0, extrapolation=0)
    mixed = linear.simulate(OSC, st, replace={"b": _b(path)})
    pure = linear.simulate(OSC, st)
    assert mixed.status == "ok" and pure.status == "ok"
    for key in ("a.y", "b.y"):
        np.testing.assert_allclose(mixed.outputs[key], pure.outputs[key], rtol=0, atol=1e-7)
    assert mixed.stats["unit_steps"] == 2 * 100


def test_cs_unit_converges_first_order_with_hold_and_second_order_with_extrapolation(cs_fmu):
    _, path = cs_fmu
    steps = np.array([0.01, 0.005, 0.0025])
    for k, expected in ((0, 1.0), (1, 2.0)):
        errs = []
        for h in steps:
            r = linear.simulate(
                OSC,
                MasterSettings(algorithm="gauss-seidel", step=h, stop_time=1.0, extrapolation=k),
                replace={"b": _b(path)},
            )
            errs.append(linear.error(OSC, r))
        order = np.polyfit(np.log(steps), np.log(errs), 1)[0]
        assert abs(order - expected) <= 0.3, (k, order, errs)


def test_cs_unit_rolls_back_bit_for_bit(cs_fmu):
    _, path = cs_fmu
    b = _b(path)
    b.initialize(0.0)
    b.set_inputs(np.array([0.7]))
    b.step(0.0, 0.1)
    saved = b.save_state()
    b.set_inputs(np.array([-0.2]))
    b.step(0.1, 0.05)
    first = b.outputs()
    b.set_inputs(np.array([5.0]))
    b.step(0.15, 0.3)  # somewhere else entirely
    b.restore_state(saved)
    b.set_inputs(np.array([-0.2]))
    b.step(0.1, 0.05)
    np.testing.assert_array_equal(b.outputs(), first)
    b.discard_state(saved)
    b.close()


def test_newton_and_adaptive_couple_a_cs_unit_through_rollback(cs_fmu):
    _, path = cs_fmu
    newton = linear.simulate(
        OSC,
        MasterSettings(algorithm="newton", step=0.01, stop_time=0.5, coupling_tolerance=1e-9),
        replace={"b": _b(path)},
    )
    assert newton.status == "ok" and newton.stats["coupling_not_converged"] == 0
    fixed = linear.simulate(
        OSC,
        MasterSettings(algorithm="jacobi-iterated", step=0.01, stop_time=0.5, coupling_tolerance=1e-9),
        replace={"b": _b(path)},
    )
    np.testing.assert_allclose(newton.outputs["b.y"], fixed.outputs["b.y"], atol=1e-8)
    ada = linear.simulate(
        OSC,
        MasterSettings(algorithm="gauss-seidel", step=0.05, stop_time=0.5, adaptive=True, tolerance=1e-4),
        replace={"b": _b(path)},
    )
    assert ada.status == "ok" and ada.stats["macro_steps"] > 10


def test_a_cs_unit_without_fmu_state_cannot_join_an_algorithm_that_rolls_back(cs_fmu, tmp_path):
    version, _ = cs_fmu
    builder = pytest.importorskip("pythonfmu.builder" if version == "2.0" else "pythonfmu3.builder")
    name = f"first_order_cs{version[0]}_stateless"
    script = tmp_path / f"{name}.py"
    script.write_text(testsystems.cs_slave_source(version, name))
    path = builder.FmuBuilder.build_FMU(script, dest=tmp_path)  # no FMU state
    r = linear.simulate(
        OSC, MasterSettings(algorithm="jacobi", step=0.01, stop_time=0.1), replace={"b": _b(path)}
    )
    assert r.status == "ok"  # the explicit algorithms never roll back
    with pytest.raises(CosimError, match="cannot roll back"):
        linear.simulate(
            OSC, MasterSettings(algorithm="newton", step=0.01, stop_time=0.1), replace={"b": _b(path)}
        )
