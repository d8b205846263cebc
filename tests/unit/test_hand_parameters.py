"""Parameter files of the hand work: the hand set's sources, and the coil's core law chosen in the
parameter file (``core_law = { value = "soft_iron", source = ... }``) with the scene key
overriding it.  Both routes to the soft-iron law give the same moment, bit for bit."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cosim_models import PARAMETERS_DIR

import cosim
from cosim.config import params, scene
from cosim.errors import InputError
from cosim.parts import hand

PAPER_LINE = 'core_law = { value = "paper",'


def _coil_file(tmp_path: Path, law: str) -> str:
    text = (PARAMETERS_DIR / "paper_coil.toml").read_text()
    assert PAPER_LINE in text
    path = tmp_path / f"coil_{law}.toml"
    path.write_text(text.replace(PAPER_LINE, f'core_law = {{ value = "{law}",'))
    return str(path)


def _scene(parameters: str, core_law: str | None = None) -> dict[str, Any]:
    coil = {
        "type": "coil",
        "parameters": parameters,
        "position": {"value": [0, 0, 0], "unit": "m"},
        "axis": {"value": [0, 0, 1], "unit": "1"},
        "voltage": {"value": 10.25, "unit": "V"},
        "thermal": False,
    }
    if core_law is not None:
        coil["core_law"] = core_law
    return {
        "scene": {"name": "coil", "description": "one coil", "stop_time": {"value": 10, "unit": "ms"}},
        "master": {"step": {"value": 1, "unit": "ms"}},
        "parts": {"coil": coil},
        "connections": [],
    }


def _moment(raw: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
    ds = cosim.run(scene.from_dict(raw, "coil.toml"))
    assert ds.attrs["status"] == "ok"
    return ds["coil__moment"].values, json.loads(ds.attrs["parameter_sources"])


def test_core_law_from_the_parameter_file_or_the_scene_gives_the_same_moment(tmp_path: Path) -> None:
    soft_file = _coil_file(tmp_path, "soft_iron")
    by_scene, _ = _moment(_scene("paper_coil", "soft_iron"))
    by_file, sources = _moment(_scene(soft_file))
    np.testing.assert_array_equal(by_file, by_scene)  # the same law, the same FMU: bit for bit
    assert "core_law" in sources["coil"]
    paper, _ = _moment(_scene("paper_coil"))  # the bundled file names the paper's law
    overridden, _ = _moment(_scene(soft_file, "paper"))  # the scene key wins over the file
    np.testing.assert_array_equal(overridden, paper)
    # and the two laws differ: at 10 ms (5 L/R) the soft core gives about a quarter of the moment
    assert by_scene[-1] == pytest.approx(0.26 * paper[-1], rel=0.1)


def test_a_core_law_choice_is_checked_where_it_is_written(tmp_path: Path) -> None:
    bad = _coil_file(tmp_path, "hard_ferrite")
    with pytest.raises(
        InputError, match=r"values\.core_law: expected one of paper, soft_iron, got 'hard_ferrite'"
    ):
        params.load(bad, "coil")
    text = (PARAMETERS_DIR / "paper_coil.toml").read_text()
    plain = tmp_path / "no_source.toml"
    start = text.index(PAPER_LINE)
    plain.write_text(text[:start] + 'core_law = "paper"\n')
    with pytest.raises(InputError, match=r"values\.core_law: expected \{ value = \"NAME\", source"):
        params.load(str(plain), "coil")
    assert params.load("paper_coil", "coil").choices == {"core_law": "paper"}


def test_every_hand_value_has_a_source(tmp_path: Path) -> None:
    text = (PARAMETERS_DIR / "rbo_hand.toml").read_text()
    assert len(hand.load("rbo_hand")["fingers"]) == 5
    path = tmp_path / "hand.toml"
    path.write_text(text.replace(', source = "estimate: 28 mm finger spacing, as the adduction scenes"', ""))
    with pytest.raises(InputError, match=r"fingers\.index\.base: every value needs a source"):
        hand.load(str(path))
