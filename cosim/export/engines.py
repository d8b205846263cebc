"""Run an SSP archive in other co-simulation engines, and in ours, with one output format.

Each runner takes the archive, the scalar variables to record
(``"component.variable"``), the stop time and the macro step [s], and returns
an :class:`EngineRun`: the communication points ``t0 + k h`` (``k = 1 .. n``:
every engine's values after its k-th step) and the recorded values there.
An engine that cannot be imported raises :class:`EngineUnavailable`, whose
message says how to install it.

| engine | Python package | algorithm | FMI |
|---|---|---|---|
| ``cosim`` | this project (:func:`cosim.export.ssp_run.run_result`, ``engine_like``) | Jacobi, zero-order hold | 2.0, 3.0 CS |
| ``libcosim`` | ``libcosimpy`` (Open Simulation Platform) | fixed-step Jacobi | 1.0, 2.0 CS |
| ``fmpy-ssp`` | ``fmpy`` (``fmpy.ssp.simulate_ssp``) | fixed-step Jacobi; every connector starts at 0 | 1.0, 2.0 CS |

FMPy's runner (FMPy 0.3.32, ``fmpy/ssp/simulation.py``) starts every connector at 0.0
(``simulate_ssp``, line 180) and sets every input connector before each ``doStep``
(``do_step``, line 129), so in the first macro step every connected input is 0 whatever the FMUs'
start values or the SSV bindings say; it loads every FMU that is not FMI 1.0 as FMI 2.0
(``instantiate_fmu``, line 103). An archive it can run: FMI 2.0 FMUs and ``cosim export
--target fmpy`` (connections carry deviations from the consistent initial values, which are 0
at the start time; docs/export.md).
| ``ecos`` | ``ecospy`` (needs the system's ``libtbb.so.12``) | fixed-step Jacobi | 1.0-3.0 CS |

libcosim counts time in integer nanoseconds: the step is passed as
``round(h * 1e9)`` ns and must be exact there (``1e-4`` given as a float
would silently become 0 in ``from_step_size``).
"""

from __future__ import annotations

import io
import subprocess
import sys
import tempfile
import time as _time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import CosimError
from cosim.export import engine_child


class EngineUnavailable(CosimError):
    """The engine's Python package (or a library it needs) is not installed."""


@dataclass
class EngineRun:
    """Values after each macro step: ``time[k] = t0 + (k + 1) h``; ``values["comp.var"][k]``."""

    engine: str
    time: np.ndarray
    values: dict[str, np.ndarray]
    wall_time: float
    notes: list[str] = field(default_factory=list)


def _grid(t0: float, stop_time: float, step: float) -> tuple[int, np.ndarray]:
    n = round((stop_time - t0) / step)
    if n < 1 or abs(t0 + n * step - stop_time) > 1e-9 * max(1.0, stop_time):
        raise CosimError(f"stop time {stop_time:g} s is not a whole number of macro steps {step:g} s")
    return n, t0 + step * np.arange(1, n + 1)


def run_cosim(ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """Our master on the archive: Jacobi, zero-order hold, outputs sampled after ``doStep``."""
    from cosim.export import ssp_run

    n, grid = _grid(0.0, stop_time, step)
    t = _time.perf_counter()
    result, units = ssp_run.run_result(
        ssp, algorithm="jacobi", step=step, stop_time=stop_time, engine_like=True
    )
    wall = _time.perf_counter() - t
    if result.status == "failed":
        raise CosimError(f"cosim: {result.message}")
    values = {}
    for name in variables:
        comp, var = name.split(".", 1)
        port = next(p for p in units[comp].outputs_.values() if var in p.names)
        values[name] = np.asarray(result.outputs[f"{comp}.{port.name}"][1 : n + 1, port.names.index(var)])
    return EngineRun("cosim", np.asarray(result.time[1 : n + 1]), values, wall)


def _adapter(engine: str, ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """A foreign engine of :mod:`cosim.export.engine_child`, in this process."""
    n, grid = _grid(0.0, stop_time, step)
    try:
        out, wall = engine_child.ADAPTERS[engine](ssp, variables, n, step)
    except engine_child.Unavailable as exc:
        raise EngineUnavailable(str(exc)) from None
    except engine_child.EngineFailed as exc:
        raise CosimError(str(exc)) from None
    return EngineRun(engine, grid, {v: out[:, j] for j, v in enumerate(variables)}, wall)


def run_libcosim(ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """libcosim (``libcosimpy``): the archive's own system, fixed step ``h`` in integer ns."""
    return _adapter("libcosim", ssp, variables, stop_time, step)


def run_ecos(ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """ecos (``ecospy``): the archive with its ``scene`` parameter set, fixed step ``h``."""
    return _adapter("ecos", ssp, variables, stop_time, step)


def run_fmpy_ssp(ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """FMPy's ``fmpy.ssp.simulate_ssp``: it applies parameters only when handed a set, so the
    components' SSV files are passed as one set with names prefixed by the component."""
    from fmpy import read_model_description
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    n, grid = _grid(0.0, stop_time, step)
    ssd = read_ssd(str(ssp))
    params = []
    with zipfile.ZipFile(ssp) as z:
        for comp in find_components(ssd.system):
            md = read_model_description(io.BytesIO(z.read(comp.source)))
            if md.fmiVersion not in ("1.0", "2.0"):  # FMPy would load it as FMI 2.0 and fail
                raise CosimError(
                    f"fmpy-ssp: {comp.source} is FMI {md.fmiVersion}; FMPy's simulate_ssp loads every FMU "
                    "as FMI 1.0 or 2.0 (export with --fmi 2)"
                )
            # SSP 1.0 ignores bound names that match no FMU variable; FMPy would raise KeyError
            known = {v.name for v in md.modelVariables}
            for binding in comp.parameterBindings:
                for pset in binding.parameterValues:
                    params += [
                        Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value, unit=p.unit)
                        for p in pset.parameters
                        if p.name in known
                    ]
    t = _time.perf_counter()
    try:
        rows = simulate_ssp(
            str(ssp), stop_time=stop_time, step_size=step, parameter_set=ParameterSet(parameters=params)
        )
    except Exception as exc:  # FMPy raises bare Exception / FMICallException
        raise CosimError(f"fmpy-ssp: {exc}") from None
    wall = _time.perf_counter() - t
    # a row holds the values after the step that starts at its 'time'; FMPy adds the step up, so
    # it may take one step more than n
    values = {v: np.asarray(rows[v][:n], dtype=float) for v in variables}
    notes = ["every connector starts at 0 (FMPy does not read initial outputs): use --target fmpy"]
    return EngineRun("fmpy-ssp", grid, values, wall, notes)


def vector(run: EngineRun, port: str) -> np.ndarray:
    """A recorded vector port (``"finger.tip_position"``: its ``_x``, ``_y``, ``_z`` scalars) as (n, 3)."""
    return np.stack([run.values[f"{port}_{c}"] for c in "xyz"], axis=1)


def distance(run: EngineRun, a: str, b: str) -> np.ndarray:
    """``|a - b|`` [m] of two recorded position ports, at every communication point.

    Computed from state and constant outputs, it is the same quantity in every engine; an
    algebraic FMU's output (the magnetic block's ``gap``) is not: read after a step, it reflects
    the inputs the engine has set by then, which some engines have already updated (ecos) and
    others not (libcosim, FMPy, our master)."""
    return np.asarray(np.linalg.norm(vector(run, a) - vector(run, b), axis=1))


ENGINES: dict[str, Callable[[Path, list[str], float, float], EngineRun]] = {
    "cosim": run_cosim,
    "libcosim": run_libcosim,
    "fmpy-ssp": run_fmpy_ssp,
    "ecos": run_ecos,
}
"""Every SSP runner by name (the rows of the README's interoperability table)."""


def run(
    engine: str, ssp: str | Path, variables: list[str], stop_time: float, step: float, isolated: bool = False
) -> EngineRun:
    """Run ``ssp`` in ``engine`` (a key of :data:`ENGINES`) to ``stop_time`` with macro step ``step``.

    ``isolated``: in a child process, so that an engine that aborts the process (libcosim calls
    ``std::terminate`` on some FMU errors, ecos may crash) costs this run only; then the crash is
    a :class:`~cosim.errors.CosimError` naming the signal."""
    if engine not in ENGINES:
        raise CosimError(f"unknown engine '{engine}' (expected {', '.join(ENGINES)})")
    if isolated:
        return _isolated(engine, Path(ssp), list(variables), float(stop_time), float(step))
    return ENGINES[engine](Path(ssp), list(variables), float(stop_time), float(step))


def _isolated(engine: str, ssp: Path, variables: list[str], stop_time: float, step: float) -> EngineRun:
    """A foreign engine in a child process that loads only numpy and the engine (``engine_child.py``)."""
    if engine not in engine_child.ADAPTERS:  # our master and FMPy raise, they do not abort
        return ENGINES[engine](ssp, variables, stop_time, step)
    n, grid = _grid(0.0, stop_time, step)
    with tempfile.TemporaryDirectory(prefix="cosim-engine-") as tmp:
        out = Path(tmp) / "run.npz"
        args = [sys.executable, engine_child.__file__, engine, str(ssp), str(n), repr(step), str(out)]
        proc = subprocess.run(args + variables, capture_output=True, text=True)
        message = (
            [ln for ln in proc.stdout.splitlines() if ln.strip()] or [f"{engine}: exit {proc.returncode}"]
        )[-1]
        if proc.returncode < 0:
            raise CosimError(f"{engine}: the engine crashed (signal {-proc.returncode})")
        if proc.returncode == 3:
            raise EngineUnavailable(message)
        if proc.returncode != 0 or not out.exists():
            raise CosimError(message)
        with np.load(out) as data:
            values = np.asarray(data["values"])
            return EngineRun(
                engine, grid, {v: values[:, j] for j, v in enumerate(variables)}, float(data["wall"])
            )


__all__ = ["ENGINES", "EngineRun", "EngineUnavailable", "distance", "run", "vector"]
