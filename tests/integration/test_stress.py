"""The stress suite (cosim.verification.stress): every case ends as its expected outcome says."""

from __future__ import annotations

import pytest

from cosim import cli
from cosim.verification import stress

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("case", stress.CASES, ids=[c.name for c in stress.CASES])
def test_stress_case_ends_as_written_down(case):
    outcome = case.run()
    assert outcome.passed, f"{case.name}: expected {case.expected}; observed {outcome.observed}"


def test_cosim_accuracy_stress_reports_every_case(monkeypatch, tmp_path, capsys):
    cases = [c for c in stress.CASES if c.name in ("zero_current", "far_apart")]
    monkeypatch.setattr(stress, "CASES", cases)
    assert cli.main(["accuracy", "--stress", "--out", str(tmp_path / "stress.md")]) == 0
    out = capsys.readouterr().out
    assert "2 of 2 cases as expected" in out and "PASS  zero_current" in out
    table = (tmp_path / "stress.md").read_text()
    assert all(c.expected in table for c in cases)
