"""Infeasible schedule requests end with one line naming the constraint, exit code 2."""

from __future__ import annotations

import pytest

from cosim import cli

CASES = [
    ("limit below ambient", "long_hold", ["schedule.temperature_max=15 degC"], "temperature_max", "ambient"),
    (
        "force no current gives",
        "long_hold",
        ["schedule.holding_force=20 N"],
        "holding_force",
        "largest force",
    ),
    (
        "force only an overheating current gives",
        "long_hold",
        ["schedule.holding_force=8.45 N"],
        "temperature_max",
        "heats",
    ),
    (
        "unreachable target",
        "guidance_soft_landing",
        ["parts.target.offset=[60, 10, 4] mm"],
        "arrival",
        "unreachable",
    ),
    (
        "hold from t = 0",
        "long_hold",
        ["schedule.ramp=0 s", "schedule.horizon=1200 s"],
        "holding_force",
        "ramp",
    ),
    ("no schedule table", "guidance", [], "[schedule]", "no [schedule]"),
    (
        "nodes off the macro step",
        "guidance_soft_landing",
        ["schedule.intervals=6"],
        "schedule.intervals",
        "fall on the macro step 0.0005 s",
    ),
    ("unknown problem", "long_hold", ["schedule.problem=fly"], "schedule.problem", "expected one of"),
    (
        "target not an element",
        "long_hold",
        ["schedule.target=magnetics"],
        "schedule.target",
        "expected a coil",
    ),
]


@pytest.mark.parametrize("label,scene,sets,key,expected", CASES, ids=[c[0] for c in CASES])
def test_infeasible_request_names_the_constraint(tmp_path, capsys, label, scene, sets, key, expected):
    argv = ["schedule", scene, "--out", str(tmp_path / "s.h5")]
    for item in sets:
        argv += ["--set", item]
    code = cli.main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and err.startswith("cosim: error:"), err
    assert key in err and expected in err, err
    assert not (tmp_path / "s.h5").exists()
