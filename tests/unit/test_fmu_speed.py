"""Step 4 of the FMU post-processing (:mod:`cosim.assembly.fmu_fixes`): the model code compiled at
``-O2`` (the directional derivatives at ``-O0``) gives the same numbers, bit for bit, as CasADi's
unoptimised build.  The speed itself is measured in ``benchmarks/bench_performance.py``."""

from __future__ import annotations

import ctypes
import zipfile
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
import pytest
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver

import cosim
from cosim.assembly import build, fmu_fixes
from cosim.errors import BuildError
from cosim.master import monolithic


def _started(path: Path, where: Path, parameters: dict[str, float]) -> tuple[FMU3Model, Any]:
    md = fmpy.read_model_description(str(path))
    fmu = FMU3Model(
        guid=md.guid,
        unzipDirectory=fmpy.extract(str(path), str(where)),
        modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName=where.name,
    )
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setFloat64([vr[n] for n in parameters], list(parameters.values()))
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.enterContinuousTimeMode()
    return fmu, md


def _evaluate(fmu: FMU3Model, md: Any, block: Any, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Derivatives, outputs and one directional-derivative column at states ``x``, inputs ``u``."""
    vr = {v.name: v.valueReference for v in md.modelVariables}
    nx = len(x)
    fmu.setFloat64([vr[n] for n in block.names("inputs")], u.tolist())
    fmu.setContinuousStates((ctypes.c_double * nx)(*x), nx)
    dx = (ctypes.c_double * nx)()
    fmu.getContinuousStateDerivatives(dx, nx)
    y = fmu.getFloat64([vr[n] for n in block.names("outputs")])
    unknowns = [d.variable.valueReference for d in md.derivatives] + [vr[n] for n in block.names("outputs")]
    column = fmu.getDirectionalDerivative(unknowns, [vr[block.names("states")[nx // 2]]], [1.0])
    return np.concatenate([dx[:], y, column])


def test_optimised_finger_fmu_is_bit_identical_to_the_unoptimised_build(
    finger_fmu: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    block = finger_fmu.block
    monkeypatch.setenv("COSIM_FMU_DIR", str(tmp_path / "fmus"))
    with monkeypatch.context() as m:  # CasADi's own compilation: no optimisation level, no pragma
        m.setattr(fmu_fixes, "COMPILER_FLAGS", ("-O0",))
        m.setattr(fmu_fixes, "patch_model_code", lambda path, name: None)
        plain = build.build(block, force=True).path
    fast, md = _started(finger_fmu.path, tmp_path / "fast", finger_fmu.parameters)
    slow, _ = _started(plain, tmp_path / "slow", finger_fmu.parameters)
    rng = np.random.default_rng(16)
    n_values = 0
    try:
        for _ in range(40):
            x = rng.normal(scale=0.5, size=len(block.x0))
            u = rng.normal(scale=0.1, size=len(block.names("inputs")))
            a, b = _evaluate(fast, md, block, x, u), _evaluate(slow, md, block, x, u)
            assert np.all(np.isfinite(a)) and np.max(np.abs(a)) > 1.0  # a real evaluation, not zeros
            assert np.array_equal(a.view(np.int64), b.view(np.int64)), np.max(np.abs(a - b))
            n_values += a.size
    finally:
        for fmu in (fast, slow):
            fmu.terminate()
            fmu.freeInstance()
    assert n_values == 40 * 2 * (len(block.x0) + len(block.names("outputs")))


def test_only_the_directional_derivatives_are_compiled_unoptimised(finger_fmu: Any) -> None:
    name = finger_fmu.block.name
    with zipfile.ZipFile(finger_fmu.path) as z:
        code = z.read(f"sources/{name}.c").decode()
    push = code.index(f'#pragma GCC optimize ("{fmu_fixes.DERIVATIVES_OPTIMIZE}")')
    pop = code.index("#pragma GCC pop_options")
    assert code.index(f"int {name}_work_bytes(") < push < code.index(f"int fwd1_{name}(") < pop
    assert code.rindex(f"int adj1_{name}_work_bytes(") < pop
    assert f"int {name}(" not in code[push:pop]  # the model function itself stays optimised
    assert code.count("#pragma GCC") == 3


def test_unexpected_model_code_is_a_build_error(tmp_path: Path) -> None:
    path = tmp_path / "m.c"
    path.write_text("int m(void) { return 0; }\n")
    with pytest.raises(BuildError, match="m.c: unexpected CasADi model code"):
        fmu_fixes.patch_model_code(path, "m")


def _numbers(ds: Any) -> dict[str, np.ndarray]:
    return {n: v.values for n, v in ds.variables.items() if np.issubdtype(v.dtype, np.number)}


def test_monolithic_data_paths_in_place_give_the_buffered_results_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The monolithic right-hand side reads the FMUs' outputs into the master's vectors and writes
    their inputs from them in place, and its step does not read the states back before ``CVode``:
    the same numbers as through buffers and FMPy's own step (guidance, through its contact)."""
    fast = cosim.run("guidance", stop_time=0.12)
    with monkeypatch.context() as m:
        m.setattr(monolithic, "_address", lambda a, n: 0)
        m.setattr(monolithic._Cvode, "step", CVodeSolver.step)
        slow = cosim.run("guidance", stop_time=0.12)
    assert fast.attrs["algorithm"] == "monolithic"
    gap = fast["magnetics__gap_coil_target"].values.ravel()
    assert gap.min() < 1e-3 < gap.max()  # the run reaches the contact
    a, b = _numbers(fast), _numbers(slow)
    assert a.keys() == b.keys() and len(a) > 10
    for name, values in a.items():
        assert np.array_equal(values, b[name], equal_nan=True), name
