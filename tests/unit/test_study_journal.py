"""The study journal (cosim.study.store.Journal): one JSON file per finished case, read back bit for bit."""

from __future__ import annotations

import math

import numpy as np

from cosim.study import store


def test_a_case_record_comes_back_bit_for_bit_and_another_study_is_not_read(tmp_path):
    rng = np.random.default_rng(7)
    series = {"tip": rng.standard_normal((31, 3)), "gap": np.array([0.1 / 3, math.nan, math.inf, -0.0])}
    rec = {
        "index": 4,
        "status": "ok",
        "message": "limit_violated at t = 0.1 s",
        "wall_time": 0.2345678901234567,
        "session": 2,
        "metrics": {"contact_time": 0.10429357123456789, "final_gap": math.nan},
        "series": series,
    }
    journal = store.Journal(tmp_path / "s.h5", "fp-1")
    journal.write(rec)
    (journal.dir / "case-000009.json").write_text('{"fingerprint": "fp-1", "index"')  # torn: skipped
    back = journal.load("study.toml")
    assert list(back) == [4]
    got = back[4]
    assert {k: got[k] for k in ("index", "status", "message", "session")} == {
        k: rec[k] for k in ("index", "status", "message", "session")
    }
    assert got["wall_time"] == rec["wall_time"]
    assert got["metrics"]["contact_time"] == rec["metrics"]["contact_time"]
    assert math.isnan(got["metrics"]["final_gap"])
    for name, arr in series.items():
        assert got["series"][name].shape == arr.shape and got["series"][name].dtype == np.float64
        assert np.array_equal(got["series"][name], arr, equal_nan=True)
        assert np.array_equal(np.signbit(got["series"][name]), np.signbit(arr))  # -0.0 kept
    assert store.Journal(tmp_path / "s.h5", "fp-2").dir == journal.dir
    other = store.Journal(tmp_path / "s.h5", "fp-2")
    (journal.dir / "fingerprint").unlink()  # without the stamp, each file's own fingerprint decides
    assert other.load("study.toml") == {}
