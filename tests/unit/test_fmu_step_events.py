"""Step events in the model-exchange adapter, on a C test FMU that has nothing but step events.

``tests/data/step_event_fmu/`` holds the source of an FMI 2.0 model-exchange FMU (compiled with
gcc and zipped by the fixture below; no binary is committed):

    der(x) = -k x,   k = 1 1/s, x(0) = x0 = 1 m;   when x < a = 0.5 m: x := x0, resets += 1

It has no event indicators and announces no time events.  It asks for the reset only through
``fmi2CompletedIntegratorStep`` (enterEventMode) and performs it in ``fmi2NewDiscreteStates``,
so the trajectory is right only if the adapter calls ``completedIntegratorStep``, runs the
event iteration and re-initialises CVODE from the reset state.

The adapter calls ``completedIntegratorStep`` after every internal CVODE step (CVODE's one-step
mode), as the standard prescribes, so a reset happens at the end of the first internal step after
the crossing ``ln(x0 / a) / k`` = 0.693 s after the previous reset, not at the next communication
point.  Closed form: every reset interval is ``t_cross + d`` with ``0 <= d < D``, ``D`` one
internal step at ``rtol = 1e-10`` (measured: at most 0.019 s; the test allows ``D = 0.03 s``),
4 resets in 3 s; at h = 0.25 s the first reset is before the grid point 0.75 s (a late, per-macro-step
call would put it there).  The reset times are reconstructed from the first grid value after each
reset, ``t_r = t + ln(x / x0) / k``, and every recorded ``x`` is checked against ``x0 exp(-k (t - t_r))``
to 1e-8 m (CVODE at ``rtol = 1e-10``).

The same FMU declaring ``completedIntegratorStepNotNeeded = "true"`` is not asked, never resets
and follows ``x0 exp(-k t)``: the two runs differ by 0.50 m just after the first reset and by
0.94 m at the fourth, so the checks could fail (and do: with the enterEventMode flag of
``completedIntegratorStep`` forced to false, every check of a cosim run here fails).  Because the reset time
depends on ``h`` by construction, the scenes switch off the master's sampled coupling-error
estimate (``error_samples = 0``): at h = 0.25 s it rightly reports the run ``inaccurate``
(0.037 per macro step against ``accuracy = 0.01``).  (Measured before the one-step mode, when the
reset waited for the communication point; the estimate is off here for the same reason.)
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

import cosim
from cosim.units.fmu_me_events import FmuEventUnit

SRC = Path(__file__).resolve().parents[1] / "data" / "step_event_fmu"
NAME = "step_reset"
K, X0, A = 1.0, 1.0, 0.5  # [1/s], [m], [m]: the FMU's start values
H, STOP = 0.1, 3.0  # macro step [s], stop time [s]
TOL_X = 1e-8  # [m]: CVODE at rtol 1e-10 on x' = -k x, |x| <= 1 m
D = 0.03  # [s]: one internal CVODE step at rtol 1e-10 is shorter (measured at most 0.019 s)
T_CROSS = math.log(X0 / A) / K  # [s]: the crossing time after a reset


def _build(out: Path, not_needed: bool) -> Path:
    """Compile ``step_reset.c`` and zip it with its modelDescription into ``out``."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        pytest.skip(f"no C compiler '{cc}': install gcc (or set CC) to build the step-event test FMU")
    if not sys.platform.startswith("linux"):
        pytest.skip("the step-event test FMU is built for linux64 only")
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    lib = out / f"{NAME}.so"
    if not lib.exists():
        cmd = [cc, "-shared", "-fPIC", "-O2", "-Wall", f"-I{include}", str(SRC / f"{NAME}.c"), "-o", str(lib)]
        done = subprocess.run(cmd, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    xml = (SRC / "modelDescription.xml").read_text()
    if not_needed:
        xml = xml.replace(
            'modelIdentifier="step_reset"',
            'modelIdentifier="step_reset" completedIntegratorStepNotNeeded="true"',
        )
        assert "completedIntegratorStepNotNeeded" in xml
    fmu = out / (f"{NAME}_not_needed.fmu" if not_needed else f"{NAME}.fmu")
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", xml)
        z.write(lib, f"binaries/linux64/{NAME}.so")
        z.write(SRC / f"{NAME}.c", f"sources/{NAME}.c")
    return fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The FMU as written, and the same FMU declaring that it needs no completedIntegratorStep."""
    tmp = tmp_path_factory.mktemp("step-event-fmu")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_UNPACK_DIR", str(tmp / "unpacked"))  # fresh builds: keep ~/.cache clean
        yield {"needed": _build(tmp, False), "not_needed": _build(tmp, True)}


def _scene(fmu: Path, folder: Path, h: float = H) -> Path:
    path = folder / f"{fmu.stem}_{h}.toml"
    path.write_text(
        "\n".join(
            [
                "connections = []",
                "[scene]",
                f'name = "{fmu.stem}"',
                'description = "a step-event-only FMU (tests/data/step_event_fmu)"',
                f'stop_time = {{ value = {STOP}, unit = "s" }}',
                "[master]",
                'algorithm = "jacobi"',
                f'step = {{ value = {h}, unit = "s" }}',
                "rtol = 1e-10",
                "error_samples = 0",  # the reset time depends on h by construction (docstring)
                "[parts.reset]",
                'type = "fmu"',
                f'path = "{os.path.relpath(fmu, folder)}"',
                'interface = "model-exchange"',
            ]
        )
        + "\n"
    )
    return path


def _resets(t: np.ndarray, x: np.ndarray, n: np.ndarray) -> np.ndarray:
    """The reset times [s], from the first grid value after each reset: ``t_r = t + ln(x / x0) / k``."""
    first = np.flatnonzero(np.diff(n) > 0) + 1
    return t[first] + np.log(x[first] / X0) / K


def _closed_form(t: np.ndarray, resets: np.ndarray) -> np.ndarray:
    """x [m] on the grid ``t`` for the reset times ``resets``."""
    last = np.concatenate([[t[0]], resets])[np.searchsorted(resets, t, side="right")]
    return X0 * np.exp(-K * (t - last))


@pytest.mark.parametrize("h", [H, 0.25])
def test_a_step_event_resets_the_state_one_internal_step_after_the_closed_form_crossing(fmus, tmp_path, h):
    ds = cosim.run(_scene(fmus["needed"], tmp_path, h))
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    t, x, n = ds["time"].values, ds["reset__x"].values, ds["reset__resets"].values
    np.testing.assert_allclose(t, h * np.arange(round(STOP / h) + 1), rtol=0, atol=1e-12)
    resets = _resets(t, x, n)
    assert len(resets) == 4 and n[-1] == 4
    intervals = np.diff(np.concatenate([[0.0], resets]))
    assert np.all(intervals >= T_CROSS - 1e-9) and np.all(intervals < T_CROSS + D), intervals
    np.testing.assert_allclose(x, _closed_form(t, resets), rtol=0, atol=TOL_X)
    np.testing.assert_array_equal(n, np.searchsorted(resets, t, side="right"))
    assert (x >= A - TOL_X).all()  # never recorded below the threshold
    if h == 0.25:
        assert resets[0] < 0.75 - 0.02  # inside the macro step, not at its end


def test_without_completed_integrator_step_there_is_no_reset(fmus, tmp_path):
    """The control run: an importer that ignores step events would give x0 exp(-k t), no reset."""
    ds = cosim.run(_scene(fmus["not_needed"], tmp_path))
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    t = ds["time"].values
    np.testing.assert_allclose(ds["reset__x"].values, X0 * np.exp(-K * t), rtol=0, atol=TOL_X)
    assert (ds["reset__resets"].values == 0).all()
    with_events = cosim.run(_scene(fmus["needed"], tmp_path))["reset__x"].values
    assert np.max(np.abs(with_events - ds["reset__x"].values)) > 0.4  # the step events matter


def test_the_adapter_counts_one_event_per_reset_and_rolls_back_across_one(fmus):
    unit = FmuEventUnit("reset", fmus["needed"])
    assert unit.needs_step_event and unit.nz == 0 and unit.nx == 1
    assert not FmuEventUnit("reset", fmus["not_needed"]).needs_step_event
    ix, ir = unit.output_names().index("x"), unit.output_names().index("resets")
    unit.rtol = 1e-10
    unit.initialize(0.0)
    try:
        for n in range(8):
            unit.step(n * H, H)
        assert unit.event_count == 1  # the reset at T_CROSS + d, before t = 0.8 s
        t_r = 8 * H + math.log(unit.outputs()[ix] / X0) / K
        assert T_CROSS <= t_r < T_CROSS + D
        x_after = unit.outputs().copy()
        saved = unit.save_state()
        for n in range(8, 15):
            unit.step(n * H, H)
        assert unit.event_count == 2  # the second reset, before t = 1.5 s
        unit.restore_state(saved)  # back to t = 0.8 s: the FMU's own snapshot
        np.testing.assert_array_equal(unit.outputs(), x_after)
        for n in range(8, 11):
            unit.step(n * H, H)
        assert unit.outputs()[ir] == 1  # the FMU's count: the second reset is undone
        assert unit.outputs()[ix] == pytest.approx(X0 * math.exp(-K * (11 * H - t_r)), abs=TOL_X)
    finally:
        unit.close()


def test_fmpy_with_a_fine_output_interval_resets_the_same_fmu_at_the_same_times(fmus, tmp_path):
    """An independent importer: FMPy's ``simulate_fmu`` asks after each output interval, so with an
    interval of 1 ms its reset times are within that interval (and D) of ours."""
    dt = 1e-3  # [s]
    ref = fmpy.simulate_fmu(
        str(fmus["needed"]),
        stop_time=STOP,
        output_interval=dt,
        relative_tolerance=1e-10,
        output=["x", "resets"],
    )
    t, n = np.asarray(ref["time"]), np.asarray(ref["resets"])
    t_fmpy = t[1:][np.diff(n) > 0]  # FMPy records before and after an event: the time of each rise
    ds = cosim.run(_scene(fmus["needed"], tmp_path))
    ours = _resets(ds["time"].values, ds["reset__x"].values, ds["reset__resets"].values)
    assert len(t_fmpy) == len(ours) == 4
    assert np.all(np.abs(t_fmpy - ours) <= D + dt), t_fmpy - ours
