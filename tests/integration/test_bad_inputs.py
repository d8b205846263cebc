"""The bad-input corpus: every case is one line on stderr and an exit code, never a traceback.

Each case is a TOML file under ``tests/data/bad_inputs/<class>/`` (the format is in
``tests/data/bad_inputs/README.md``): the ``cosim`` arguments, the files to write
first, the expected exit code and a regular expression for the one-line message.
Cases run in this process through :func:`cosim.cli.main` (fast) unless they say
``mode = "subprocess"`` (a FIFO, a hang to time out, a process-level fault).
"""

from __future__ import annotations

import importlib.util
import os
import random
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
from cosim_models import SCENES_DIR

from cosim import cli
from cosim.assembly import build

DATA = Path(__file__).resolve().parents[1] / "data"
CORPUS = DATA / "bad_inputs"
CASES = sorted(CORPUS.glob("*/*.toml"))
SETUPS = Path(__file__).with_name("bad_input_setups.py")
KEYS = {"description", "argv", "exit_code", "message", "mode", "timeout", "env", "setup", "files"}


def _subst(text: str, tmp: Path) -> str:
    return (
        text.replace("{tmp}", str(tmp))
        .replace("{scenes}", str(SCENES_DIR))
        .replace("{data}", str(DATA))
        .replace("{fmus}", str(build.fmu_dir()))
    )


def _write_files(case: dict[str, Any], tmp: Path) -> None:
    for f in case.get("files", []):
        path = tmp / f["path"]
        path.parent.mkdir(parents=True, exist_ok=True)
        kind = f.get("kind", "file")
        if kind == "fifo":
            os.mkfifo(path)
        elif kind == "dir":
            path.mkdir(exist_ok=True)
        elif kind == "symlink":
            path.symlink_to(_subst(f["target"], tmp))
        elif "random_bytes" in f:
            path.write_bytes(random.Random(f.get("seed", 1)).randbytes(int(f["random_bytes"])))
        elif "repeat" in f:
            body = f["repeat"] * int(f["count"])
            path.write_text(_subst(f.get("prefix", ""), tmp) + body + _subst(f.get("suffix", ""), tmp))
        else:
            path.write_text(_subst(f["text"], tmp))


def _setup(name: str, tmp: Path) -> None:
    spec = importlib.util.spec_from_file_location("bad_input_setups", SETUPS)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    getattr(module, name)(tmp)


def _run(
    case: dict[str, Any], argv: list[str], env: dict[str, str], capsys: Any, monkeypatch: Any
) -> tuple[int, str, str]:
    if case.get("mode", "inprocess") == "subprocess":
        proc = subprocess.run(
            [sys.executable, "-m", "cosim", *argv],
            capture_output=True,
            text=True,
            timeout=float(case.get("timeout", 20)),
            env={**os.environ, **env},
        )
        return proc.returncode, proc.stdout, proc.stderr
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_corpus_size_and_classes() -> None:
    """At least 100 cases, across the classes the issue names."""
    classes = {p.parent.name for p in CASES}
    assert len(CASES) >= 100, len(CASES)
    assert {"scene", "set", "study", "schedule", "cli"} <= classes, classes


@pytest.mark.parametrize("path", CASES, ids=[f"{p.parent.name}/{p.stem}" for p in CASES])
def test_bad_input(path: Path, tmp_path: Path, capsys: Any, monkeypatch: Any) -> None:
    case = tomllib.loads(path.read_text())
    assert set(case) <= KEYS, f"{path}: unknown keys {set(case) - KEYS}"
    monkeypatch.chdir(tmp_path)  # default outputs (out/...) and logs land in the case's directory
    _write_files(case, tmp_path)
    if "setup" in case:
        _setup(case["setup"], tmp_path)
    argv = [_subst(a, tmp_path) for a in case["argv"]]
    env = {k: _subst(v, tmp_path) for k, v in case.get("env", {}).items()}
    code, out, err = _run(case, argv, env, capsys, monkeypatch)
    lines = [line for line in err.splitlines() if line.strip()]
    assert "Traceback" not in out + err, f"{path.name}: traceback\n{err}"
    assert len(lines) == 1, f"{path.name}: expected one line on stderr, got {len(lines)}:\n{err}"
    assert lines[0].startswith("cosim: error: "), f"{path.name}: {lines[0]}"
    assert re.search(case["message"], lines[0][len("cosim: error: ") :]), f"{path.name}: {lines[0]}"
    assert code == case["exit_code"], f"{path.name}: exit {code}, expected {case['exit_code']}: {lines[0]}"


def _raiser(exc: BaseException) -> Any:
    def run(*args: Any, **kwargs: Any) -> Any:
        raise exc

    return run


def test_internal_error_is_one_line_with_its_traceback_in_a_log(tmp_path, capsys, monkeypatch) -> None:
    from cosim import api

    monkeypatch.setenv("COSIM_LOG_DIR", str(tmp_path / "logs"))
    monkeypatch.setattr(api, "run", _raiser(ZeroDivisionError("float division by zero")))
    code = cli.main(["run", "guidance", "--out", str(tmp_path / "o.h5")])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 70 and len(lines) == 1, err
    assert lines[0].startswith("cosim: internal error: ZeroDivisionError: float division by zero")
    log = Path(re.search(r"traceback in (\S+);", lines[0]).group(1))
    assert log.parent == tmp_path / "logs"
    assert "Traceback" in log.read_text() and "ZeroDivisionError" in log.read_text()


def test_os_error_is_one_line_and_exit_3(tmp_path, capsys, monkeypatch) -> None:
    from cosim import api

    monkeypatch.setattr(api, "run", _raiser(OSError(28, "No space left on device", "/x/o.h5")))
    code = cli.main(["run", "guidance", "--out", str(tmp_path / "o.h5")])
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 3 and lines == ["cosim: error: /x/o.h5: No space left on device"]
