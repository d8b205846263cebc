"""The foreign engines' adapters of :mod:`cosim.export.engines`, importing nothing from cosim.

:mod:`cosim.export.engines` calls them in its own process, or runs this file by its path in a
child process (``isolated=True``): then only numpy and the engine's package are loaded, not the
cosim package, and an engine that aborts the process (libcosim calls ``std::terminate`` on some
FMU errors; ecos may crash) costs that run only.

Each adapter takes the archive, the scalars to record (``"component.variable"``), the number of
macro steps ``n`` and the step, and returns the values after each step, shape ``(n, len(variables))``,
and the wall time [s] of loading and stepping.  A missing package raises :class:`Unavailable`,
anything the engine reports raises :class:`EngineFailed`.

Child mode: ``python engine_child.py ENGINE SSP N STEP OUT.npz VAR...``; exit status 0 (``OUT.npz``
holds ``values`` and ``wall``), 3 (unavailable), 1 (failed); the message is the last line of stdout.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

PARAMETER_SET = "scene"
"""The name of every SSV parameter set of an exported archive (= ``cosim.export.ssp.PARAMETER_SET``)."""


class Unavailable(Exception):
    """The engine's package, or a library it needs, cannot be loaded; the message says how to install it."""


class EngineFailed(Exception):
    """The engine refused the archive or failed in a step; the message is the engine's."""


def _text(x: str | bytes) -> str:
    return x.decode() if isinstance(x, bytes) else x


def libcosim(ssp: Path, variables: list[str], n: int, step: float) -> tuple[np.ndarray, float]:
    """libcosim (``libcosimpy``): ``from_ssp_file`` with the step in integer nanoseconds."""
    try:
        from libcosimpy._internal import get_last_error_message
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except (ImportError, OSError) as exc:
        raise Unavailable(f"libcosim: {exc} (install: pip install 'libcosimpy>=0.0.6')") from None
    step_ns = round(step * 1e9)
    if step_ns < 1 or abs(step_ns * 1e-9 - step) > 1e-15:
        raise EngineFailed(f"libcosim: macro step {step!r} s is not a whole number of nanoseconds")
    log_output_level(CosimLogLevel.ERROR)
    t = time.perf_counter()
    try:
        ex = CosimExecution.from_ssp_file(str(ssp), step_ns)
    except AssertionError:
        raise EngineFailed(f"libcosim: cannot load {ssp.name}: {get_last_error_message()}") from None
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    refs: list[tuple[int, int]] = []
    for name in variables:
        comp, var = name.split(".", 1)
        index = ex.slave_index_from_instance_name(comp)
        by_name = {_text(v.name): v.reference for v in ex.slave_variables(index)}
        refs.append((index, by_name[var]))
    out = np.empty((n, len(variables)))
    for k in range(n):
        if not ex.step(1):
            raise EngineFailed(f"libcosim: step {k + 1} failed: {get_last_error_message()}")
        for j, (index, ref) in enumerate(refs):
            out[k, j] = observer.last_real_values(index, [ref])[0]
    return out, time.perf_counter() - t


def ecos(ssp: Path, variables: list[str], n: int, step: float) -> tuple[np.ndarray, float]:
    """ecos (``ecospy``): the archive with its ``scene`` parameter sets, fixed step."""
    try:
        import ecospy
    except (ImportError, OSError) as exc:
        raise Unavailable(
            f"ecos: {exc} (install: pip install 'ecospy>=0.7.2' and the system's TBB, e.g. apt-get install libtbb12)"
        ) from None
    ecospy.EcosLib.set_log_level("err")
    t = time.perf_counter()
    try:
        sim = ecospy.EcosSimulation(step, ssp_path=str(ssp))
        sim.init(parameter_set=PARAMETER_SET)
    except Exception as exc:  # ecospy raises bare Exception with the library's message
        raise EngineFailed(f"ecos: cannot load {ssp.name}: {exc}") from None
    out = np.empty((n, len(variables)))
    ids = [v.replace(".", "::", 1) for v in variables]
    try:
        for k in range(n):
            sim.step(1)
            for j, ident in enumerate(ids):
                out[k, j] = sim.get_real(ident)
    finally:
        sim.terminate()
        sim.free()
    return out, time.perf_counter() - t


ADAPTERS = {"libcosim": libcosim, "ecos": ecos}


def main(argv: list[str]) -> int:
    engine, ssp, n, step, out, *variables = argv
    try:
        values, wall = ADAPTERS[engine](Path(ssp), variables, int(n), float(step))
    except Unavailable as exc:
        print(exc)
        return 3
    except EngineFailed as exc:
        print(exc)
        return 1
    np.savez(out, values=values, wall=np.array(wall))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
