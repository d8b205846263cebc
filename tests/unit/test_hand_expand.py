"""A part type may stand for several parts and the connections between them (the ``expand`` hook).

As in tests/unit/test_part_registry.py, the test defines small part types here and registers
them with one line each: a ``pair`` that expands into a fixed beacon and a doubler, connected;
the scene's own connections and ``[report]`` name the expanded parts' ports.  Then the bundled
``hand`` part: its fingers, placed by the palm frame, on their pressure lines.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np
import pytest

import cosim
from cosim.config import scene
from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts import REGISTRY
from cosim.parts.base import BuildContext, Expansion, PartType
from cosim.units import CasadiUnit, ConstantUnit, ports_from

# ---------------------------------------------------------------- the test part types


def _beacon(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    pos = np.asarray(part["position"], dtype=float)
    ctx.units.append(ConstantUnit(name, ports_from([("position", 3, "m")]), pos))


def _doubler(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    u = ca.SX.sym("u", 3)
    f = ca.Function("double", [u], [2 * u])
    ctx.units.append(CasadiUnit(name, f, ports_from([("u", 3, "m")]), ports_from([("y", 3, "m")])))


def _expand(source: str, name: str, part: dict[str, Any]) -> Expansion:
    parts = {
        f"{name}_a": {"type": "beacon", "position": {"value": part["position"], "unit": "m"}},
        f"{name}_b": {"type": "doubler"},
    }
    return parts, [(f"{name}_a.position", f"{name}_b.u")]


def _nothing(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    ctx.initial[name] = {"position": list(part["position"])}


BEACON = PartType(
    "beacon", "a fixed point", {"type": Field("str"), "position": Field("vector", "m")}, _beacon, 5
)
DOUBLER = PartType("doubler", "y = 2 u", {"type": Field("str")}, _doubler, 5)
PAIR = PartType(
    "pair", "a beacon and a doubler", {"type": Field("str"), "position": Field("vector", "m")}, _nothing, 5,
    expand=_expand,
)  # fmt: skip


@pytest.fixture
def registered(monkeypatch: Any) -> None:
    for part in (BEACON, DOUBLER, PAIR):
        monkeypatch.setitem(REGISTRY, part.name, part)  # one registry line each


def _scene(
    connections: list[dict[str, str]] | None = None, extra: dict[str, Any] | None = None
) -> dict[str, Any]:
    return {
        "scene": {
            "name": "pair",
            "description": "an expanding part",
            "stop_time": {"value": 3, "unit": "ms"},
        },
        "master": {"step": {"value": 1, "unit": "ms"}},
        "parts": {"p": {"type": "pair", "position": {"value": [1, 2, 3], "unit": "mm"}}, **(extra or {})},
        "connections": connections or [],
    }


def test_an_expanded_part_runs_with_its_generated_connection(registered: None) -> None:
    sc = scene.from_dict(_scene(), "pair.toml")
    assert sc.expanded == {"p": ["p_a", "p_b"]}
    assert list(sc.parts) == ["p", "p_a", "p_b"]
    assert sc.connections == [("p_a", "position", "p_b", "u")]
    ds = cosim.run(sc)
    assert ds.attrs["status"] == "ok"
    np.testing.assert_allclose(ds["p_b__y"].values, np.tile([2e-3, 4e-3, 6e-3], (4, 1)), rtol=1e-15)


def test_scene_connections_name_the_expanded_parts_ports(registered: None) -> None:
    extra = {"q": {"type": "doubler"}}
    sc = scene.from_dict(_scene([{"from": "p_b.y", "to": "q.u"}], extra), "pair.toml")
    ds = cosim.run(sc)
    np.testing.assert_allclose(ds["q__y"].values[-1], [4e-3, 8e-3, 12e-3], rtol=1e-15)


def test_expansion_errors_are_one_line(registered: None) -> None:
    with pytest.raises(InputError, match=r"parts\.p_a: also a part of 'p'"):
        scene.from_dict(_scene(extra={"p_a": {"type": "doubler"}}), "pair.toml")
    # a scene connection into an input the expansion already feeds
    extra = {"r": {"type": "beacon", "position": {"value": [0, 0, 0], "unit": "m"}}}
    with pytest.raises(InputError, match=r"input 'p_b\.u' is already fed by connections\[0\]"):
        scene.from_dict(_scene([{"from": "r.position", "to": "p_b.u"}], extra), "pair.toml")


# ---------------------------------------------------------------- the hand part


def _hand(**table: Any) -> dict[str, Any]:
    return {
        "scene": {"name": "hand", "description": "a hand", "stop_time": {"value": 1, "unit": "ms"}},
        "master": {"step": {"value": 1, "unit": "ms"}},
        "parts": {"h": {"type": "hand", "parameters": "rbo_hand", **table}},
        "connections": [],
    }


def test_the_hand_places_its_fingers_by_the_palm_frame() -> None:
    lines = {"fingers": {"value": 12, "unit": "kPa"}, "thumb": {"value": 30, "unit": "kPa"}}
    sc = scene.from_dict(
        _hand(
            lines=lines,
            fingers=["index", "thumb"],
            position={"value": [10, 0, 5], "unit": "mm"},
            yaw={"value": 90, "unit": "deg"},
        ),
        "hand.toml",
    )
    assert sc.expanded == {"h": ["h_index", "h_thumb"]}
    index, thumb = sc.parts["h_index"], sc.parts["h_thumb"]
    # the palm frame turned by 90 deg: the index base (0, 28, 0) mm goes to (-28, 0, 0) mm, then + origin
    np.testing.assert_allclose(index["base"], [10e-3 - 28e-3, 0.0, 5e-3], atol=1e-15)
    np.testing.assert_allclose(thumb["base"], [10e-3, -40e-3, 5e-3], atol=1e-15)
    assert index["base_yaw"] == pytest.approx(math.pi / 2, abs=1e-15)
    assert thumb["base_yaw"] == pytest.approx(3 * math.pi / 2, abs=1e-15)
    # one pressure per line: the index is on "fingers", the thumb on "thumb"
    assert index["pressure"] == pytest.approx(12e3, rel=1e-15)
    assert thumb["pressure"] == pytest.approx(30e3, rel=1e-15)
    assert index["parameters"] == "pneuflex_abduction"
    assert index["axis_local"] == [0.0, 0.0, -1.0]


def test_the_hand_refuses_what_it_cannot_mean() -> None:
    line = {"fingers": {"value": 10, "unit": "kPa"}}
    with pytest.raises(InputError, match=r"parts\.h\.fingers: unknown finger 'pinky'"):
        scene.from_dict(_hand(lines=line, fingers=["pinky"]), "hand.toml")
    with pytest.raises(InputError, match=r"parts\.h\.lines\.thumb: missing pressure of this line"):
        scene.from_dict(_hand(lines=line), "hand.toml")  # every finger: the thumb's line is missing
    both = {**line, "thumb": {"value": 10, "unit": "kPa"}}
    with pytest.raises(InputError, match=r"parts\.h\.lines\.thumb: no chosen finger is on this line"):
        scene.from_dict(_hand(lines=both, fingers=["index"]), "hand.toml")
    with pytest.raises(InputError, match=r"parts\.h\.lines\.fingers: expected a non-negative value"):
        scene.from_dict(
            _hand(lines={"fingers": {"value": -1, "unit": "kPa"}}, fingers=["index"]), "hand.toml"
        )
