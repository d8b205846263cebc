"""Study files: expansion into cases (grid, case list, Latin hypercube) and one-line errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cosim.config import params
from cosim.errors import InputError
from cosim.study.schema import load

HEAD = """
[study]
name = "t"
scene = "guidance"
design = "{design}"
{extra}

[results]
metrics = ["contact_time"]
"""


def _write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _study(tmp_path: Path, body: str, design: str = "grid", extra: str = "") -> Path:
    return _write(tmp_path, HEAD.format(design=design, extra=extra) + body)


GRID = """
[parameters.current]
key = "parts.coil.voltage"
derive = "current_at_R20"
values = [0.1, 0.41]
unit = "A"

[parameters.offset]
key = "parts.target.offset"
direction = [25, 10, 4]
values = [20, 27.2, 35]
unit = "mm"

[parameters.pressure]
key = "parts.finger.pressure"
start = 8
stop = 12
step = 2
unit = "kPa"
"""


def test_grid_is_the_product_in_c_order_with_si_coordinates(tmp_path: Path) -> None:
    st = load(_study(tmp_path, GRID))
    assert st.shape == (2, 3, 3)
    assert len(st.cases) == 18
    r20 = params.load("paper_coil", "coil").values["R20"]
    # the last parameter varies fastest (C order, as the dataset's grid dimensions)
    first, second, last = st.cases[0], st.cases[1], st.cases[-1]
    assert first["parts.finger.pressure"] == (8.0, "kPa") and second["parts.finger.pressure"] == (10.0, "kPa")
    assert last["parts.coil.voltage"] == (pytest.approx(0.41 * r20, rel=1e-15), "V")
    # offset: a vector of the stated length along [25, 10, 4]
    vec, unit = last["parts.target.offset"]
    assert unit == "mm"
    assert math.dist(vec, (0, 0, 0)) == pytest.approx(35.0, rel=1e-14)
    assert np.cross(vec, [25, 10, 4]) == pytest.approx(np.zeros(3), abs=1e-12)
    current, offset, pressure = st.parameters
    assert current.unit == "A" and current.coord == [0.1, 0.41]
    assert current.aux["values"] == pytest.approx([0.1 * r20, 0.41 * r20], rel=1e-15)
    assert offset.unit == "m" and offset.coord == pytest.approx([0.020, 0.0272, 0.035], rel=1e-14)
    assert pressure.unit == "Pa" and pressure.coord == pytest.approx([8e3, 10e3, 12e3], rel=1e-14)


def test_ranges_num_step_and_log(tmp_path: Path) -> None:
    body = """
[parameters.v]
key = "parts.coil.voltage"
start = 2
stop = 10
num = 5
[parameters.p]
key = "parts.finger.pressure"
start = 1
stop = 100
num = 3
spacing = "log"
unit = "Pa"
"""
    st = load(_study(tmp_path, body))
    v, p = st.parameters
    assert v.coord == pytest.approx([2, 4, 6, 8, 10], abs=1e-12)  # no unit: the scene file's (V)
    assert v.overrides[0] == (2.0, None)
    assert p.coord == pytest.approx([1, 10, 100], rel=1e-12)


def test_case_list_zips_the_values(tmp_path: Path) -> None:
    body = """
[parameters.v]
key = "parts.coil.voltage"
values = [5, 10, 12]
unit = "V"
[parameters.p]
key = "parts.finger.pressure"
values = [10, 9, 8]
unit = "kPa"
"""
    st = load(_study(tmp_path, body, design="cases"))
    assert st.shape == (3,)
    assert [c["parts.coil.voltage"][0] for c in st.cases] == [5, 10, 12]
    assert [c["parts.finger.pressure"][0] for c in st.cases] == [10, 9, 8]


def test_latin_hypercube_one_sample_per_stratum_and_seeded(tmp_path: Path) -> None:
    body = """
[parameters.v]
key = "parts.coil.voltage"
low = 2
high = 12
unit = "V"
[parameters.d]
key = "parts.target.offset"
direction = [25, 10, 4]
low = 20
high = 40
unit = "mm"
"""
    n = 16
    a = load(_study(tmp_path, body, "latin_hypercube", f"samples = {n}\nseed = 7"))
    b = load(_study(tmp_path, body, "latin_hypercube", f"samples = {n}\nseed = 7"))
    c = load(_study(tmp_path, body, "latin_hypercube", f"samples = {n}\nseed = 8"))
    assert a.cases == b.cases and a.cases != c.cases
    for p, (lo, hi) in zip(a.parameters, [(2.0, 12.0), (0.020, 0.040)], strict=True):
        u = (np.asarray(p.coord) - lo) / (hi - lo)
        # the Latin property: each of the n equal strata of [0, 1) holds exactly one sample
        assert sorted(np.floor(u * n).astype(int)) == list(range(n))


def test_fingerprint_ignores_comments_and_follows_values(tmp_path: Path) -> None:
    a = load(_study(tmp_path, GRID)).fingerprint
    b = load(_study(tmp_path, "# a comment\n" + GRID)).fingerprint
    c = load(_study(tmp_path, GRID.replace("35]", "36]"))).fingerprint
    assert a == b and a != c


def test_non_physical_value_is_not_a_study_error(tmp_path: Path) -> None:
    """A negative pressure is a failed case at run time, not a bad study file."""
    body = """
[parameters.p]
key = "parts.finger.pressure"
values = [10, -2]
unit = "kPa"
"""
    st = load(_study(tmp_path, body))
    assert len(st.cases) == 2


BAD = [
    ("unknown top key", GRID + "\n[colour]\nx = 1\n", "colour", "unknown key"),
    (
        "unknown parameter key",
        GRID.replace('derive = "current_at_R20"', 'derive = "current_at_R20"\nstepp = 1'),
        "parameters.current.stepp",
        "unknown key",
    ),
    (
        "not a scene key",
        GRID.replace('key = "parts.finger.pressure"', 'key = "parts.finger.presure"'),
        "parameters.pressure.key",
        "parts.finger.presure: unknown key",
    ),
    (
        "not a parameter of the coil",
        GRID.replace('key = "parts.finger.pressure"', 'key = "parts.coil.params.Rth"'),
        "parameters.pressure.key",
        "unknown parameter for a coil",
    ),
    (
        "no such part",
        GRID.replace('key = "parts.finger.pressure"', 'key = "parts.thumb.pressure"'),
        "parameters.pressure.key",
        "parts.thumb",
    ),
    ("empty list", GRID.replace("values = [0.1, 0.41]", "values = []"), "parameters.current.values", "empty"),
    ("empty range (step)", GRID.replace("step = 2", "step = -2"), "parameters.pressure", "empty range"),
    (
        "empty range (num)",
        GRID.replace("step = 2", "num = 0"),
        "parameters.pressure.num",
        "empty range",
    ),
    ("unit mismatch", GRID.replace('unit = "kPa"', 'unit = "V"'), "parameters.pressure", "unit mismatch"),
    (
        "derive on a non-voltage",
        GRID.replace('key = "parts.coil.voltage"', 'key = "parts.finger.pressure"', 1),
        "parameters.current.derive",
        "parts.COIL.voltage",
    ),
]


@pytest.mark.parametrize(("what", "text", "key", "expected"), BAD, ids=[b[0] for b in BAD])
def test_bad_study_one_line_error(tmp_path: Path, what: str, text: str, key: str, expected: str) -> None:
    path = _study(tmp_path, text)
    with pytest.raises(InputError) as info:
        load(path)
    err = info.value
    assert err.source == str(path)
    assert err.key.startswith(key), f"{what}: {err}"
    assert expected in str(err), f"{what}: {err}"
    assert "\n" not in str(err)


def test_design_specific_keys(tmp_path: Path) -> None:
    body = """
[parameters.v]
key = "parts.coil.voltage"
low = 2
high = 12
"""
    with pytest.raises(InputError, match="study.seed: a latin_hypercube design needs 'seed'"):
        load(_study(tmp_path, body, "latin_hypercube", "samples = 4"))
    with pytest.raises(InputError, match="parameters.v: a grid design takes values"):
        load(_study(tmp_path, body))
    cases = '[parameters.v]\nkey = "parts.coil.voltage"\nvalues = [1, 2]\n[parameters.p]\nkey = "parts.finger.pressure"\nvalues = [10]\n'
    with pytest.raises(InputError, match="one value per case"):
        load(_study(tmp_path, cases, "cases"))
