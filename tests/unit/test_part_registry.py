"""Adding a part type is one module and one registry line (docs/architecture.md).

The test defines a small part type here, as a new module would (a fixed beacon: a constant
unit with a position and a height from its own parameter file), registers it with one line
and runs a scene that uses it through the front door.  Nothing else in the package is told
about it: scene validation, parameter files, the build, the ``[report]`` table and the
dataset all read the registry.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from cosim_models.block import Var

import cosim
from cosim.config import params, scene
from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts import REGISTRY, build_order, report_schema
from cosim.parts.base import COMMON, BuildContext, PartType, parameter_schema
from cosim.units import ConstantUnit, ports_from

# ---------------------------------------------------------------- the new part type's module

HEIGHT = Var("height", "m", "beacon height", check="positive")


def _build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    pos = np.asarray(part["position"], dtype=float)
    height = ctx.psets[name].values["height"]
    ports = ports_from([("position", 3, "m"), ("height", 1, "m")])
    ctx.units.append(ConstantUnit(name, ports, np.concatenate([pos, [height]])))
    ctx.initial[name] = {"position": pos.tolist()}


def _report(result: Any, beacon: str, spec: Any, data_vars: dict[str, Any], scalars: dict[str, Any]) -> None:
    scalars["beacon_height"] = (float(result.outputs[f"{beacon}.height"][-1, 0]), "m", "beacon height")


BEACON = PartType(
    name="beacon",
    description="a fixed beacon (test part type)",
    scene={**COMMON, "position": Field("vector", "m")},
    parameters=parameter_schema((HEIGHT,)),
    build=_build,
    stage=5,
    report_key="beacon",
    report_field=Field("str", required=False, default=""),
    report=_report,
)


# ---------------------------------------------------------------- the scene that uses it


def _scene(tmp_path: Any, height: str = "25", extra: dict[str, Any] | None = None) -> dict[str, Any]:
    pfile = tmp_path / "tall_beacon.toml"
    pfile.write_text(
        'description = "a test beacon"\n[values]\n'
        f'height = {{ value = {height}, unit = "mm", source = "estimate: test value" }}\n'
    )
    return {
        "scene": {"name": "beacon", "description": "one beacon", "stop_time": {"value": 5, "unit": "ms"}},
        "master": {"step": {"value": 1, "unit": "ms"}},
        "parts": {
            "b": {
                "type": "beacon",
                "parameters": str(pfile),
                "position": {"value": [1, 2, 3], "unit": "mm"},
                **(extra or {}),
            }
        },
        "connections": [],
        "report": {"beacon": "b"},
    }


def test_an_unregistered_part_type_is_refused(tmp_path: Any) -> None:
    with pytest.raises(InputError, match=r"parts\.b\.type: unknown part type 'beacon'"):
        scene.from_dict(_scene(tmp_path), "beacon.toml")


def test_a_registered_part_type_runs_through_the_front_door(tmp_path: Any, monkeypatch: Any) -> None:
    monkeypatch.setitem(REGISTRY, "beacon", BEACON)  # the one registry line
    assert build_order()[-1] is BEACON  # stage 5: after the magnetic block
    assert "beacon" in report_schema()
    assert set(params.SCHEMAS["beacon"]) == {"height"}
    ds = cosim.run(scene.from_dict(_scene(tmp_path), "beacon.toml"))
    assert ds.attrs["status"] == "ok"
    assert ds.sizes["time"] == 6  # t0 + k h, k = 0..5
    np.testing.assert_allclose(ds["b__position"].values, np.tile([1e-3, 2e-3, 3e-3], (6, 1)), rtol=1e-15)
    assert float(ds["beacon_height"]) == pytest.approx(0.025, rel=1e-15)  # 25 mm in SI
    assert ds["beacon_height"].attrs["units"] == "m"


def test_a_registered_part_type_gets_the_schema_checks(tmp_path: Any, monkeypatch: Any) -> None:
    monkeypatch.setitem(REGISTRY, "beacon", BEACON)
    with pytest.raises(InputError, match=r"parts\.b\.colour: unknown key"):
        scene.from_dict(_scene(tmp_path, extra={"colour": "red"}), "beacon.toml")
    sc = scene.from_dict(_scene(tmp_path, height="-1"), "beacon.toml")
    with pytest.raises(InputError, match=r"values\.height: expected a positive value .*non-physical"):
        cosim.run(sc)
