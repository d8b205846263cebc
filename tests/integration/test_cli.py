"""The CLI: bad input is one line naming file, key and expectation, exit 2, no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from cosim_models import SCENES_DIR

from cosim import cli

GUIDANCE = (SCENES_DIR / "guidance.toml").read_text()


def _scene(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


CASES = [
    (
        "unknown key",
        GUIDANCE.replace('law = "dipole"', 'law = "dipole"\ncolour = "red"'),
        "parts.magnetics.colour",
        "unknown key",
    ),
    (
        "wrong type",
        GUIDANCE.replace('initial = "equilibrium"', "initial = 3"),
        "parts.finger.initial",
        "expected a string",
    ),
    (
        "missing part",
        GUIDANCE.replace('to = "magnetics.coil_moment"', 'to = "magnetix.coil_moment"'),
        "connections[3].to",
        "unknown part 'magnetix'",
    ),
    (
        "missing key",
        GUIDANCE.replace('voltage = { value = 10.25, unit = "V" }', ""),
        "parts.coil.voltage",
        "missing required key",
    ),
    (
        "unit mismatch",
        GUIDANCE.replace(
            'voltage = { value = 10.25, unit = "V" }', 'voltage = { value = 10.25, unit = "A" }'
        ),
        "parts.coil.voltage",
        "unit mismatch",
    ),
    (
        "negative mass",
        GUIDANCE.replace('type = "coil"', 'type = "coil"\nparams = { mass = { value = -5, unit = "g" } }'),
        "parts.coil.params.mass",
        "non-physical",
    ),
    (
        "zero turns",
        GUIDANCE.replace('type = "coil"', 'type = "coil"\nparams = { turns = { value = 0, unit = "1" } }'),
        "parts.coil.params.turns",
        "positive",
    ),
    (
        "unknown part type",
        GUIDANCE.replace('type = "permanent_magnet"', 'type = "magnet"'),
        "parts.target.type",
        "unknown part type",
    ),
    ("bad toml", GUIDANCE.replace("[master]", "[master"), "<file>", "invalid TOML"),
    (
        "negative step",
        GUIDANCE.replace('step = { value = 0.5, unit = "ms" }', 'step = { value = -0.5, unit = "ms" }'),
        "master.step",
        "positive",
    ),
]


@pytest.mark.parametrize("label,text,key,expected", CASES, ids=[c[0] for c in CASES])
def test_bad_scene_is_one_line_error(tmp_path, capsys, label, text, key, expected):
    path = _scene(tmp_path, text)
    code = cli.main(["run", str(path), "--out", str(tmp_path / "o.h5")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and key in err and expected in err, err
    assert "Traceback" not in err


def test_connection_unit_mismatch_is_caught_on_load(tmp_path, capsys):
    text = GUIDANCE.replace(
        'from = "coil.moment"\nto = "magnetics.coil_moment"',
        'from = "coil.current"\nto = "magnetics.coil_moment"',
    )
    path = _scene(tmp_path, text)
    code = cli.main(["run", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "connections[3]" in err and "unit mismatch" in err and "[A]" in err, err


def test_connection_size_mismatch_is_caught_on_load(tmp_path, capsys):
    text = GUIDANCE.replace(
        'from = "coil.moment"\nto = "magnetics.coil_moment"',
        'from = "coil.moment"\nto = "magnetics.coil_axis"',
    ).replace(  # one source per input: the axis input is fed by the moment only
        'from = "finger.tip_axis"\nto = "magnetics.coil_axis"',
        'from = "finger.tip_axis"\nto = "magnetics.coil_moment"',
    )
    path = _scene(tmp_path, text)
    code = cli.main(["run", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "size mismatch" in err, err


def test_unknown_scene_name(capsys):
    assert cli.main(["run", "no_such_scene"]) == 2
    err = capsys.readouterr().err
    assert "unknown scene" in err and "guidance" in err


def test_subprocess_error_has_no_traceback(tmp_path):
    path = _scene(tmp_path, GUIDANCE.replace('law = "dipole"', 'law = "quadrupole"'))
    proc = subprocess.run(
        [sys.executable, "-m", "cosim", "run", str(path)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "parts.magnetics.law" in proc.stderr and "dipole" in proc.stderr


@pytest.mark.slow
def test_cli_run_writes_dataset_and_plot(tmp_path):
    out = tmp_path / "g.h5"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cosim",
            "run",
            "guidance",
            "--out",
            str(out),
            "--stop-time",
            "0.15",
            "--set",
            "parts.coil.voltage=10.25 V",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.exists() and out.with_suffix(".png").stat().st_size > 10_000
    assert "time to contact" in proc.stdout and "wall time" in proc.stdout


@pytest.mark.slow
def test_fmus_build_list_validate(capsys):
    assert cli.main(["fmus", "build"]) == 0
    built = capsys.readouterr().out
    assert "finger8-" in built and "coil-" in built and "coil_isothermal-" in built
    assert cli.main(["fmus", "list"]) == 0
    assert "finger8" in capsys.readouterr().out
    assert cli.main(["fmus", "validate"]) == 0
    out = capsys.readouterr().out
    assert "valid" in out and "problem" not in out


def test_fmus_validate_missing_file(capsys):
    assert cli.main(["fmus", "validate", "/nonexistent/x.fmu"]) == 2
    assert "FMU not found" in capsys.readouterr().err
