"""The post-processing steps of the model-exchange FMUs (cosim.assembly.fmu_fixes), one test each."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import fmpy
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model

from cosim.assembly import fmu_fixes
from cosim.errors import BuildError

FMI3_ERROR = 3


@pytest.fixture
def model(coil_thermal_fmu: Any, tmp_path: Path) -> Any:
    path = coil_thermal_fmu.path
    md = fmpy.read_model_description(str(path))
    fmu = FMU3Model(
        guid=md.guid,
        unzipDirectory=fmpy.extract(str(path), str(tmp_path / "coil")),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="coil",
    )
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    yield fmu, {v.name: v.valueReference for v in md.modelVariables}
    fmu.terminate()
    fmu.freeInstance()


def test_unknown_value_references_return_an_error_status(model: Any) -> None:
    fmu, vr = model
    for bad in (max(vr.values()) + 1, 10_000, 2**32 - 1):
        for call in (
            lambda b: fmu.getFloat64([b]),
            lambda b: fmu.setFloat64([b], [1.0]),
            lambda b: fmu.getDirectionalDerivative([vr["current"]], [b], [1.0]),
        ):
            with pytest.raises(FMICallException) as info:
                call(bad)
            assert info.value.status == FMI3_ERROR
    assert fmu.getFloat64([vr["current"]]) == [0.0]  # the instance is still usable


def test_time_has_value_reference_zero_and_reads_the_current_time(model: Any) -> None:
    fmu, vr = model
    assert vr["time"] == 0
    fmu.setTime(0.375)
    assert fmu.getFloat64([vr["time"]]) == [0.375]
    with pytest.raises(FMICallException):
        fmu.setFloat64([vr["time"]], [1.0])  # the independent variable cannot be set


def test_not_implemented_types_answer_error_not_fatal(model: Any) -> None:
    fmu, vr = model
    assert fmu.getInt32([]) == []  # an empty request is fine
    with pytest.raises(FMICallException) as info:
        fmu.getInt32([vr["current"]])
    assert info.value.status == FMI3_ERROR


def test_patch_refuses_an_unexpected_wrapper(tmp_path: Path) -> None:
    src = tmp_path / "x_wrap.c"
    src.write_text("int main(void) { return 0; }\n")
    with pytest.raises(BuildError, match="unexpected CasADi FMU wrapper"):
        fmu_fixes.patch_wrapper(src)
