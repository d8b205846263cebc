"""The ``type = "fmu"`` part: its table is checked against the FMU's modelDescription on load."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cosim.assembly.builder import assemble
from cosim.config.scene import from_dict
from cosim.errors import InputError
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.units.fmu_me_events import FmuEventUnit

DATA = Path(__file__).resolve().parents[1] / "data" / "reference-fmus"
SOURCE = str(DATA / "scene.toml")  # the FMU paths below are relative to this (absent) file


def scene(**part: Any) -> dict[str, Any]:
    table = {"type": "fmu", "path": "fmi3/BouncingBall.fmu", **part}
    return {
        "scene": {"name": "t", "description": "d", "stop_time": {"value": 1.0, "unit": "s"}},
        "master": {"step": {"value": 0.01, "unit": "s"}, "algorithm": "jacobi"},
        "parts": {"ball": table},
        "connections": [],
    }


def test_start_values_are_converted_into_the_fmu_variables_units_and_the_interface_defaults_to_cs():
    sc = from_dict(scene(parameters={"g": {"value": -981.0, "unit": "cm/s2"}, "e": 0.5}), SOURCE)
    unit = assemble(sc).units[0]
    assert isinstance(unit, FmuCoSimulationUnit)
    assert unit.start == pytest.approx({"g": -9.81, "e": 0.5}, rel=1e-15)
    assert unit.outputs_["h"].unit == "m" and unit.outputs_["v"].unit == "m/s"  # from the declared types
    me = assemble(from_dict(scene(interface="model-exchange"), SOURCE)).units[0]
    assert isinstance(me, FmuEventUnit)


@pytest.mark.parametrize(
    ("part", "key", "message"),
    [
        ({"path": "nowhere.fmu"}, "parts.ball.path", "FMU file not found"),
        (
            {"parameters": {"gravity": 1.0}},
            "parts.ball.parameters.gravity",
            "not a variable of BouncingBall.fmu",
        ),
        ({"parameters": {"v_min": 0.2}}, "parts.ball.parameters.v_min", "settable start value"),
        ({"parameters": {"g": -9.81}}, "parts.ball.parameters.g", r"the FMU variable is in \[m/s2\]"),
        ({"parameters": {"g": {"value": 1, "unit": "m"}}}, "parts.ball.parameters.g", "unit mismatch"),
        ({"rename": {"height": "z"}}, "parts.ball.rename.height", "not an input or output"),
        ({"rename": {"h": "a b"}}, "parts.ball.rename.h", "expected a port name"),
        ({"units": {"h": "mm"}}, "parts.ball.units.h", r"the FMU gives it a unit \[m\]"),
        ({"interface": "co-sim"}, "parts.ball.interface", "expected one of"),
        ({"path": "fmi3/Feedthrough.fmu"}, "parts.ball", "String input 'String_input'"),
        ({"inputs": {"h": 1.0}}, "parts.ball.inputs.h", "has no input 'h'"),
    ],
)
def test_a_bad_fmu_part_is_one_line_naming_the_key(part, key, message):
    with pytest.raises(InputError, match=message) as info:
        assemble(from_dict(scene(**part), SOURCE))
    assert str(info.value).startswith(f"{SOURCE}: {key}:") and "\n" not in str(info.value)


def test_renamed_ports_with_units_and_fixed_inputs_reach_the_unit():
    ignore = ["String_input", "String_output", "Binary_input", "Binary_output"]
    part = {
        "path": "fmi3/Feedthrough.fmu",
        "ignore": ignore,
        "rename": {"Float64_continuous_input": "u", "Float64_continuous_output": "y"},
        "units": {"Float64_continuous_input": "V", "Float64_continuous_output": "V"},
        "inputs": {"u": {"value": 1500.0, "unit": "mV"}, "Enumeration_input": 1},
    }
    sc = from_dict(scene(**part), SOURCE)
    with pytest.raises(InputError, match="input ball.Float32_continuous_input is not connected"):
        assemble(sc)
    others = [
        p for p in FmuCoSimulationUnit("x", DATA / "fmi3" / "Feedthrough.fmu", ignore=tuple(ignore)).inputs
    ]
    part["inputs"] |= {p: 0 for p in others if p not in ("Float64_continuous_input", "Enumeration_input")}
    asm = assemble(from_dict(scene(**part), SOURCE))
    unit = asm.units[0]
    assert unit.inputs["u"].unit == "V" and unit.outputs_["y"].unit == "V"
    np.testing.assert_array_equal(asm.fixed_inputs[("ball", "u")], [1.5])
