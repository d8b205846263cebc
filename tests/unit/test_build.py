"""FMU build: cache by content hash, FMPy validation, missing compiler."""

from __future__ import annotations

import dataclasses

import pytest

from cosim.assembly import build
from cosim.config import params
from cosim.errors import BuildError
from cosim.parts import coil as coil_part


@pytest.fixture(scope="module")
def coil_pset():
    return params.load("paper_coil", "coil")


def test_build_is_cached_and_valid(coil_pset):
    block = coil_part.fmu_block(coil_pset)
    first = build.build(block)
    mtime = first.path.stat().st_mtime_ns
    again = build.build(block)
    assert again.path == first.path and again.path.stat().st_mtime_ns == mtime
    assert build.validate(first.path) == []


def test_hash_changes_with_parameters_and_options(coil_pset):
    block = coil_part.fmu_block(coil_pset)
    changed = dataclasses.replace(block, p0=(block.p0[0] * 1.01, *block.p0[1:]))
    assert build.content_hash(changed) != build.content_hash(block)
    iso = coil_part.fmu_block(coil_pset, thermal=False)
    assert build.content_hash(iso) != build.content_hash(block)


def test_missing_compiler_is_a_one_line_error(coil_pset, monkeypatch, tmp_path):
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path))
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(BuildError) as info:
        build.build(coil_part.fmu_block(coil_pset))
    msg = str(info.value)
    assert "gcc" in msg and "install" in msg and "\n" not in msg
