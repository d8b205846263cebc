"""Parameter files: SI conversion of the bundled sets, one-line errors naming file and key."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import pytest
from cosim_models import PARAMETERS_DIR

from cosim.config import params
from cosim.errors import InputError


def _bundled(name: str) -> dict[str, Any]:
    return tomllib.loads((PARAMETERS_DIR / f"{name}.toml").read_text())


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, float)):
        return repr(x)
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in x.items()) + " }"
    if isinstance(x, list):
        return "[" + ", ".join(_toml_value(v) for v in x) + "]"
    raise TypeError(type(x))


def _write(path: Path, data: dict[str, Any]) -> Path:
    """A parameter file from ``data`` (top-level scalars, then tables)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture
def coil_data() -> dict[str, Any]:
    return _bundled("paper_coil")


def test_bundled_coil_is_converted_to_si() -> None:
    pset = params.load("paper_coil", "coil")
    v = pset.values
    assert v["area"] == pytest.approx(133e-6, rel=1e-14)
    assert v["core_volume"] == pytest.approx(2655e-9, rel=1e-14)
    assert v["L"] == pytest.approx(0.05, rel=1e-14)
    assert v["T_amb"] == pytest.approx(293.15, rel=1e-15)
    assert v["T_limit"] == pytest.approx(403.15, rel=1e-15)
    assert v["mass"] == pytest.approx(0.052, rel=1e-14)
    assert v["contact_radius"] == pytest.approx(0.01, rel=1e-14)
    assert set(v) == set(params.SCHEMAS["coil"])
    assert pset.units["C_th"] == "J/K"
    assert all(s.strip() for s in pset.sources.values())
    assert pset.name == "paper_coil"
    assert len(pset.sha256) == 64


def test_bundled_finger_and_magnet_are_converted_to_si() -> None:
    f = params.load("pneuflex", "finger").values
    assert f["segment_length"] == pytest.approx(11.875e-3, rel=1e-14)
    assert f["segment_mass"] == pytest.approx(2.5e-3, rel=1e-14)
    assert f["d_flex"] == pytest.approx(4e-3, rel=1e-14)
    assert f["bend_per_pressure"] == pytest.approx(0.75 * math.pi / 180.0 / 1e3, rel=1e-14)
    m = params.load("n52_d10h5", "permanent_magnet").values
    assert m["diameter"] == pytest.approx(0.010, rel=1e-14)
    assert m["height"] == pytest.approx(0.005, rel=1e-14)
    assert m["mass"] == pytest.approx(2.9e-3, rel=1e-14)


def test_a_copy_of_a_bundled_file_loads_from_its_path(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path / "copy.toml", coil_data)
    assert params.load(str(path), "coil").values == params.load("paper_coil", "coil").values


def _assert_input_error(exc: pytest.ExceptionInfo[InputError], path: Path, key: str, *words: str) -> None:
    err = exc.value
    assert err.source == str(path)
    assert err.key == key
    message = str(err)
    assert str(path) in message
    assert key in message
    assert "\n" not in message
    for w in words:
        assert w in message


def test_missing_source_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    del coil_data["values"]["R20"]["source"]
    path = _write(tmp_path / "no_source.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.R20", "source")


def test_blank_source_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"]["L"]["source"] = "   "
    path = _write(tmp_path / "blank_source.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.L", "source")


def test_unknown_parameter_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"]["resistivity"] = {"value": 1.7e-8, "unit": "Ohm.m", "source": "copper"}
    path = _write(tmp_path / "unknown_param.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.resistivity", "unknown parameter", "R20")


def test_unknown_top_level_key_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["author"] = "someone"
    path = _write(tmp_path / "unknown_top.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "author", "unknown key")


def test_unknown_key_inside_a_value_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"]["turns"]["tolerance"] = 0.1
    path = _write(tmp_path / "unknown_inner.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.turns")


@pytest.mark.parametrize(
    "key, unit",
    [("R20", "H"), ("L", "Ohm"), ("area", "mm"), ("T_amb", "Pa"), ("mass", "N"), ("alpha", "K")],
)
def test_wrong_unit_is_an_input_error(tmp_path: Path, coil_data, key: str, unit: str) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"][key]["unit"] = unit
    path = _write(tmp_path / "wrong_unit.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, f"values.{key}", "unit mismatch", unit)


def test_unparsable_unit_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"]["C_th"]["unit"] = "J/(kg.K)"
    path = _write(tmp_path / "bad_unit.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.C_th", "unit")


@pytest.mark.parametrize(
    "kind, name, key", [("coil", "paper_coil", "mass"), ("permanent_magnet", "n52_d10h5", "mass")]
)
def test_negative_mass_is_an_input_error(tmp_path: Path, kind: str, name: str, key: str) -> None:
    data = _bundled(name)
    data["values"][key]["value"] = -data["values"][key]["value"]
    path = _write(tmp_path / f"negative_{name}.toml", data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), kind)
    _assert_input_error(exc, path, f"values.{key}", "non-negative", "non-physical")


@pytest.mark.parametrize("key, value", [("turns", 0), ("R20", -25.0), ("L", 0.0), ("T_amb", -300.0)])
def test_non_positive_values_are_input_errors(tmp_path: Path, coil_data, key: str, value: float) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"][key]["value"] = value
    path = _write(tmp_path / "nonpositive.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, f"values.{key}", "positive")


def test_missing_parameter_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    del coil_data["values"]["R_th"]
    path = _write(tmp_path / "missing.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.R_th", "missing", "K/W")


def test_non_numeric_value_is_an_input_error(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    coil_data["values"]["L"]["value"] = "fifty"
    path = _write(tmp_path / "string.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "values.L", "number")


def test_missing_description_and_bad_toml(tmp_path: Path, coil_data) -> None:  # type: ignore[no-untyped-def]
    del coil_data["description"]
    path = _write(tmp_path / "nodesc.toml", coil_data)
    with pytest.raises(InputError) as exc:
        params.load(str(path), "coil")
    _assert_input_error(exc, path, "description")
    bad = tmp_path / "bad.toml"
    bad.write_text("description = 'x'\n[values\n")
    with pytest.raises(InputError) as exc:
        params.load(str(bad), "coil")
    _assert_input_error(exc, bad, "<file>", "invalid TOML")


def test_unknown_parameter_set_name() -> None:
    with pytest.raises(InputError) as exc:
        params.load("no_such_set", "coil", source="scene.toml", key="parts.c.parameters")
    assert exc.value.source == "scene.toml"
    assert exc.value.key == "parts.c.parameters"
    assert "paper_coil" in str(exc.value)


def test_overrides_are_converted_and_checked() -> None:
    pset = params.load(
        "paper_coil",
        "coil",
        "scene.toml",
        "parts.c.parameters",
        overrides={"R20": {"value": 30, "unit": "Ohm"}},
    )
    assert pset.values["R20"] == 30.0
    assert pset.overrides == {"R20": 30.0}
    assert pset.sources["R20"].startswith("scene override")
    pset = params.load("paper_coil", "coil", overrides={"L": {"value": 20, "unit": "mH"}})
    assert pset.values["L"] == pytest.approx(0.02, rel=1e-14)
    with pytest.raises(InputError) as exc:
        params.load(
            "paper_coil",
            "coil",
            "scene.toml",
            "parts.c.parameters",
            overrides={"R20": {"value": 3, "unit": "H"}},
        )
    assert exc.value.source == "scene.toml"
    assert exc.value.key == "parts.c.params.R20"
    with pytest.raises(InputError) as exc:
        params.load(
            "paper_coil",
            "coil",
            "scene.toml",
            "parts.c.parameters",
            overrides={"Rx": {"value": 3, "unit": "Ohm"}},
        )
    assert exc.value.key == "parts.c.params.Rx"
    with pytest.raises(InputError) as exc:
        params.load(
            "paper_coil",
            "coil",
            "scene.toml",
            "parts.c.parameters",
            overrides={"mass": {"value": -1, "unit": "g"}},
        )
    assert exc.value.key == "parts.c.params.mass"
    assert "non-physical" in str(exc.value)
