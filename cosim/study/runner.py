"""Batch studies: parameter sweeps of a scene on a process pool or a Dask cluster (docs/studies.md).

``cosim.study("studies/guidance_current_offset.toml", out="out/s.h5")`` loads
and validates the study (:mod:`cosim.study.schema`), checks the metrics and
time series against a two-step run of the base scene (which also builds the
FMUs, so workers only load them from ``fmus/``), then runs the cases:
in-process for one worker, on a local process pool by default, or on Dask
distributed when a scheduler address is given (``"local"`` starts a
LocalCluster on the loopback interface).

Nothing is lost and nothing is computed twice: every finished case is written
at once, atomically, to its own small JSON file in the journal directory
``OUT.h5.cases/``; the study file ``OUT.h5`` is rewritten from the journal
(atomically: a complete file or the previous one, never a torn one) at the
start, every few seconds and at the end, with ``status = "pending"`` for cases
not run yet.  Rerunning the same command skips every case found in ``OUT.h5``
or in the journal.  When every case is done the journal is removed.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import json
import logging
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import tomllib
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim import api
from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.core import files
from cosim.core.quantities import UnitError, to_si
from cosim.errors import CosimError, InputError
from cosim.study import store
from cosim.study.parameters import check_overrides
from cosim.study.schema import Study
from cosim.study.schema import load as load_study

SNAPSHOT_SECONDS = 5.0
"""Longest time between two rewrites of the study file while cases finish (the journal has them all)."""
MAX_ATTEMPTS = 3
"""A case whose worker process dies this many times is recorded as failed."""


@dataclass(frozen=True)
class CaseSpec:
    """Everything a worker needs to run one case (no paths: the scene travels as text)."""

    index: int
    scene_text: str
    scene_source: str
    overrides: dict[str, Any]
    algorithm: str | None
    step: float | None
    stop_time: float | None
    metrics: tuple[str, ...]
    series: tuple[str, ...]
    times: tuple[float, ...]


def _failed(index: int, message: str, wall_time: float = math.nan) -> dict[str, Any]:
    return {
        "index": index,
        "status": "failed",
        "message": message,
        "wall_time": wall_time,
        "metrics": {},
        "series": {},
    }


def decimate(ds: xr.Dataset, name: str, times: np.ndarray) -> np.ndarray:
    """``ds[name]`` at ``times``: the recorded sample where a time is on the run's grid
    (to 1e-9 of a step), linear interpolation between samples otherwise, NaN after the run's end."""
    t = ds["time"].values
    data = ds[name].transpose("time", ...).values.astype(float)
    out = np.full((len(times),) + data.shape[1:], np.nan)
    if len(t) == 0:
        return out
    h = float(t[1] - t[0]) if len(t) > 1 else 1.0
    inside = (times >= t[0] - 1e-9 * h) & (times <= t[-1] + 1e-9 * h)
    flat, res = data.reshape(len(t), -1), out.reshape(len(times), -1)
    for j in range(flat.shape[1]):
        res[inside, j] = np.interp(times[inside], t, flat[:, j])
    k = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    for cand in (k, np.clip(k - 1, 0, len(t) - 1)):
        hit = inside & (np.abs(t[cand] - times) <= 1e-9 * h)
        res[hit] = flat[cand[hit]]
    return out


def _case_settings(
    meta: dict[str, Any], overrides: dict[str, Any]
) -> tuple[str | None, float | None, float | None]:
    """The algorithm, step and stop time a case runs with: the study's, unless the case itself sets
    the scene key (a swept ``master.algorithm``, ``master.step`` or ``scene.stop_time``: None lets the
    case's own value stand)."""
    return (
        None if "master.algorithm" in overrides else meta["algorithm"],
        None if "master.step" in overrides else meta["step"],
        None if "scene.stop_time" in overrides else meta["stop_time"],
    )


def run_case(spec: CaseSpec) -> dict[str, Any]:
    """Run one case (in a worker); never raises for a case's own failure: it is recorded."""
    t0 = time.perf_counter()
    try:
        raw = scene_mod.apply_overrides(tomllib.loads(spec.scene_text), spec.overrides, spec.scene_source)
        sc = scene_mod.from_dict(raw, spec.scene_source, spec.scene_text)
        ds = api.run(sc, algorithm=spec.algorithm, step=spec.step, stop_time=spec.stop_time)
    except CosimError as exc:  # the case's input: a failed case
        return _failed(spec.index, " ".join(str(exc).split()), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a bug: status "error", its traceback kept in the store
        rec = _failed(
            spec.index,
            f"internal error: {type(exc).__name__}: {' '.join(str(exc).split())}\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
            time.perf_counter() - t0,
        )
        rec["status"] = "error"
        return rec
    times = np.asarray(spec.times)
    return {
        "index": spec.index,
        "status": str(ds.attrs["status"]),
        "message": " ".join(str(ds.attrs["message"]).split()),
        "wall_time": time.perf_counter() - t0,
        "metrics": {m: float(ds[m]) for m in spec.metrics if m in ds},
        "series": {v: decimate(ds, v, times) for v in spec.series if v in ds},
    }


# ---------------------------------------------------------------------------------------------- set-up


def _preflight(st: Study) -> dict[str, Any]:
    """Run the base scene for two macro steps: builds its FMUs; checks metrics and series names."""
    sc = check_overrides(st.scene_path, st.fixed)
    if sc.master is None:
        raise InputError(
            st.source, "study.scene", f"scene '{sc.name}' is not a co-simulation scene (no [master])"
        )
    step = float(st.master.get("step", sc.master["step"]))
    stop = float(st.master.get("stop_time", sc.scene["stop_time"]))
    algorithm = str(st.master.get("algorithm", sc.master["algorithm"]))
    try:
        ds = api.run(sc, algorithm=algorithm, step=step, stop_time=2 * step)
    except CosimError as exc:
        raise CosimError(
            f"{st.source}: the base scene with the study's overrides does not run: {exc}"
        ) from None
    scalars = sorted(str(k) for k in ds.data_vars if ds[k].ndim == 0)
    meta: dict[str, Any] = {"metrics": {}, "series": {}, "success": {}, "step": step, "stop_time": stop}
    meta["algorithm"], meta["fmu_sha256"], meta["versions"] = (
        algorithm,
        ds.attrs["fmu_sha256"],
        ds.attrs["versions"],
    )
    for m in st.metrics:
        if m not in scalars:
            raise InputError(
                st.source,
                "results.metrics",
                f"'{m}' is not a scalar metric of scene '{sc.name}' (metrics: {', '.join(scalars)})",
            )
        meta["metrics"][m] = {
            "units": ds[m].attrs.get("units", "1"),
            "long_name": ds[m].attrs.get("long_name", m),
        }
    for m, c in st.success.items():
        unit = meta["metrics"][m]["units"]
        try:
            conv = {
                b: (None if c[b] is None else to_si(float(c[b]), c["unit"], unit)) for b in ("min", "max")
            }
        except UnitError as exc:
            raise InputError(st.source, f"success.{m}.unit", f"unit mismatch: {exc}") from None
        meta["success"][m] = {**conv, "unit_si": unit}
    timed = sorted(str(k) for k in ds.data_vars if "time" in ds[k].dims)
    if st.interval is not None:
        swept_stop = [max(p.coord) for p in st.parameters if p.key == "scene.stop_time"]
        end = max([stop, *swept_stop])
        meta["times"] = np.arange(math.floor(end / st.interval + 1e-9) + 1) * st.interval
    for v in st.timeseries:
        if v not in timed:
            raise InputError(
                st.source,
                "results.timeseries",
                f"'{v}' is not a time series of scene '{sc.name}' (e.g. {', '.join(timed[:8])}, ...)",
            )
        extra = tuple(str(d) for d in ds[v].dims if d != "time")
        meta["series"][v] = {
            "dims": extra,
            "shape": (len(meta["times"]),) + tuple(ds.sizes[d] for d in extra),
            "attrs": {"units": ds[v].attrs.get("units", "1"), "long_name": ds[v].attrs.get("long_name", v)},
        }
    return meta


def _structural(value: Any) -> bool:
    """Can this override change which FMU a part needs (a string or a flag, not a number)?"""
    if isinstance(value, str):
        value = scene_mod.parse_value(value)
    return not isinstance(value, (tuple, int, float)) or isinstance(value, bool)


def prebuild(st: Study, todo: Iterable[int]) -> None:
    """Build the FMUs of every distinct structural variant of the cases before any case runs."""
    done: set[str] = {json.dumps(sorted((k, v) for k, v in st.fixed.items() if _structural(v)), default=list)}
    for i in todo:
        case = st.cases[i]
        sig = json.dumps(sorted((k, v) for k, v in case.items() if _structural(v)), default=list)
        if sig in done:
            continue
        done.add(sig)
        try:
            builder.assemble(check_overrides(st.scene_path, case))
        except CosimError:
            pass  # that case fails when it runs, with this message


# ---------------------------------------------------------------------------------------------- executors


PR_SET_PDEATHSIG = 1
"""Linux prctl option: the signal the kernel sends this process when its parent dies."""


def _die_with_parent(parent: int) -> None:
    """Ask the kernel (Linux) to SIGKILL this process the moment its parent dies, whatever it is
    doing (a polling thread waits for the GIL, which a long C call may hold for seconds)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the polling thread below still works
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _worker_init(parent: int, via_server: bool = False) -> None:
    """Pool workers: Ctrl-C is the parent's business; exit when the parent is gone (SIGKILL).

    ``parent``: the study process.  ``via_server``: the worker was forked by the forkserver (its
    direct parent, which exits when the study process does), not by the study process itself."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    direct = os.getppid() if via_server else parent
    _die_with_parent(direct)

    def watch() -> None:
        while os.getppid() == direct and files.alive(parent):
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _ping() -> int:
    return os.getpid()


WORKER_PRELOAD = "cosim.study.worker"
"""The module a forkserver imports once for all the workers it forks (:mod:`cosim.study.worker`)."""


def _forkserver(dask: bool = False) -> multiprocessing.context.BaseContext | None:
    """Start (once per process) the forkserver that forks the workers with cosim imported and
    warm (:mod:`cosim.study.worker`; with ``dask``, distributed too); None where the platform has
    no forkserver (the workers are then spawned and import everything themselves).  The server
    starts in the background: its imports overlap the base-scene run of :func:`_preflight`."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return None
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload([WORKER_PRELOAD, *(["distributed"] if dask else [])])
    from multiprocessing import forkserver

    os.environ["COSIM_FORKSERVER_PARENT"] = str(os.getpid())  # cosim.study.worker.FORKSERVER_PARENT
    forkserver.ensure_running()  # no effect if already running (with the preload it started with)
    return ctx


def _serial(specs: list[CaseSpec], handle: Callable[[dict[str, Any]], None]) -> None:
    for spec in specs:
        handle(run_case(spec))


def _pool_context() -> tuple[multiprocessing.context.BaseContext, bool]:
    """How pool workers start, and whether via the forkserver: forked from this process on Linux
    when it has no other thread (in milliseconds, with everything imported and warm from the
    preflight; :func:`study` starts the first pool before its progress bar's thread exists),
    otherwise from the forkserver (one import for all workers) or spawned."""
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return multiprocessing.get_context("fork"), False
    server = _forkserver()
    return server or multiprocessing.get_context("spawn"), server is not None


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Fork worker processes inside this: every object of this process is in the garbage collector's
    permanent generation meanwhile (:func:`gc.freeze`), so that a forked child's collections never
    traverse the heap it inherited.  A traversal writes to every page of it, which the kernel then
    copies: about 0.1 s of CPU in each new worker, during which a Dask scheduler in this process
    took 0.1 s to admit a client (measured with 2 forked workers on 2 cores)."""
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _start_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool of ``workers`` started workers (so that a case can be blamed for killing one)."""
    ctx, via_server = _pool_context()
    ex = ProcessPoolExecutor(
        workers, mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(), via_server)
    )
    try:
        with frozen_heap():  # the workers are forked on the first submission
            pings = [ex.submit(_ping) for _ in range(workers)]
        for ping in pings:
            ping.result()
    except BrokenProcessPool:
        _stop_pool(ex)
        raise CosimError(
            "the worker processes died while starting (spawned workers import the calling "
            'script: guard the call of cosim.study in a script with `if __name__ == "__main__":`)'
        ) from None
    return ex


def _stop_pool(ex: ProcessPoolExecutor) -> None:
    for proc in list(getattr(ex, "_processes", {}).values()):
        proc.terminate()
    ex.shutdown(wait=True, cancel_futures=True)


def _pool(
    specs: list[CaseSpec],
    workers: int,
    handle: Callable[[dict[str, Any]], None],
    started: tuple[ProcessPoolExecutor, dict[Future[dict[str, Any]], CaseSpec]] | None = None,
) -> None:
    """A process pool (``started``: a pool and the cases already submitted to it; then new pools
    after a worker died), one case in flight per worker (so a dead worker's case is known).  A
    worker that finished gets its next case before this process records the result (the journal
    write and the progress bar), so that it never waits for them."""
    busy = {spec.index for spec in started[1].values()} if started else set()
    pending = deque(spec for spec in specs if spec.index not in busy)
    attempts: dict[int, int] = {}
    while pending or started:
        ex, running = started or (_start_pool(workers), {})
        started = None
        try:
            while pending or running:
                _refill(ex, running, pending, workers)
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                finished, broken = _collect(done, running, pending, attempts)
                if not broken:
                    _refill(ex, running, pending, workers)
                for rec in finished:
                    handle(rec)
                if broken:
                    for fut, spec in running.items():  # lost with the pool: run again, not counted
                        fut.cancel()
                        pending.appendleft(spec)
                    running.clear()
                    break
        finally:
            _stop_pool(ex)


def _refill(
    ex: ProcessPoolExecutor,
    running: dict[Future[dict[str, Any]], CaseSpec],
    pending: deque[CaseSpec],
    workers: int,
) -> None:
    """Submit pending cases until every worker has one."""
    while pending and len(running) < workers:
        spec = pending.popleft()
        running[ex.submit(run_case, spec)] = spec


def _collect(
    done: set[Future[dict[str, Any]]],
    running: dict[Future[dict[str, Any]], CaseSpec],
    pending: deque[CaseSpec],
    attempts: dict[int, int],
) -> tuple[list[dict[str, Any]], bool]:
    """The records of the ``done`` futures (taken out of ``running``) and whether the pool broke; a
    case whose worker died goes back to ``pending`` until it has killed :data:`MAX_ATTEMPTS`."""
    finished: list[dict[str, Any]] = []
    broken = False
    for fut in done:
        spec = running.pop(fut)
        try:
            finished.append(fut.result())
        except BrokenProcessPool:
            broken = True
            attempts[spec.index] = attempts.get(spec.index, 0) + 1
            if attempts[spec.index] >= MAX_ATTEMPTS:
                message = f"the worker process died {MAX_ATTEMPTS} times running this case"
                finished.append(_failed(spec.index, message))
            else:
                pending.appendleft(spec)
    return finished, broken


QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}
"""Dask settings of the workers and the scheduler of the clusters a study starts (:func:`local_cluster`,
:class:`cosim.study.dask_run.ForkedCluster`): the statistical profiler (a thread sampling every
10 ms) off, the event loop's health check (20 ms), the nanny's memory poll (100 ms) and the
system monitor (0.5 s) less often.  Each of these threads takes the GIL from a
case whose right-hand side runs in Python through ctypes callbacks; with them the example study
took 3.5-4.0 s on a LocalCluster of 2 against 4.0-5.5 s without (side by side, load 2.3-2.5)."""


def local_cluster(workers: int) -> Any:
    """A Dask ``LocalCluster`` on 127.0.0.1 of ``workers`` single-threaded worker processes, forked
    from the forkserver with cosim imported and warm (:mod:`cosim.study.worker`) where the platform
    has one; what ``scheduler="local"`` starts for one study.  Pass ``distributed.Client(cluster)``
    as ``scheduler`` to run several studies on one cluster without starting it each time.

    The workers run with :data:`QUIET_WORKERS` (no statistical profiler, slower health checks)."""
    import dask
    from distributed import LocalCluster

    method = "forkserver" if _forkserver(dask=True) is not None else "spawn"
    with dask.config.set({"distributed.worker.multiprocessing-method": method, **QUIET_WORKERS}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
            preload=[WORKER_PRELOAD],  # its dask_setup: the workers die with their parent
        )


# ---------------------------------------------------------------------------------------------- front door


def study(
    path: str | Path,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool | None = None,
    allow_large: bool = False,
) -> xr.Dataset:
    """Run (or resume) the study in ``path``; write ``out`` (default ``out/NAME.h5``); return its dataset.

    ``workers``: processes (default: one per CPU, at most one per case; 1 runs in this
    process).  ``scheduler``: ``None`` (process pool), ``"local"`` (a Dask LocalCluster of
    ``workers`` processes on 127.0.0.1), a Dask scheduler address or a ``distributed.Client``.
    ``progress``: a progress bar on stderr (default: only on a terminal).
    One study at a time per ``out``: the store's lock is held throughout (a second writer gets a
    one-line :class:`~cosim.errors.LockError`).
    """
    st = load_study(path, allow_large=allow_large)  # allow_large: past cosim.core.limits.MAX_CASES
    out = Path(out) if out is not None else Path("out") / f"{files.safe_name(st.name)}.h5"
    out = files.check_output(out, "study dataset")
    with files.lock(out, "study store"):
        return _study(st, out, workers, scheduler, progress)


def _start_workers(
    specs: list[CaseSpec], executor: str, n_workers: int, forkable: bool
) -> tuple[tuple[ProcessPoolExecutor, dict[Future[dict[str, Any]], CaseSpec]] | None, Any]:
    """The process pool with its first cases submitted, or the forked Dask cluster
    (:class:`cosim.study.dask_run.ForkedCluster`), started while this process has no thread
    (their workers are forked from it); neither for the other executors."""
    if specs and executor == "process pool":  # the first cases run while the first snapshot is written
        ex = _start_pool(n_workers)
        return (ex, {ex.submit(run_case, spec): spec for spec in specs[:n_workers]}), None
    if specs and forkable:
        from cosim.study import dask_run

        return None, dask_run.ForkedCluster(n_workers)
    return None, None


def _first_snapshot(snapshot: Callable[[], Any], pool: Any, dask: bool) -> None:
    """The study file's first snapshot, while the pool's first cases run (on Dask, once the first
    cases are submitted: :func:`cosim.study.dask_run.run`); the pool is stopped if it fails."""
    if dask:
        return
    try:
        snapshot()
    except BaseException:
        if pool:
            _stop_pool(pool[0])
        raise


def _study(st: Study, out: Path, workers: int | None, scheduler: Any, progress: bool | None) -> xr.Dataset:
    """:func:`study` once the store is locked."""
    from tqdm import tqdm

    from cosim.study import dask_run

    forkable = scheduler == "local" and dask_run.ForkedCluster.possible()
    if scheduler == "local" and not forkable:
        _forkserver(dask=True)  # its imports overlap the preflight
    meta = _preflight(st)
    journal = store.Journal(out, st.fingerprint)
    records = store.records_from_file(out, st) if out.exists() else {}
    records.update(journal.load(st.source))
    resumed = len(records)
    session = 1 + max((int(r["session"]) for r in records.values()), default=0)
    todo = [i for i in range(len(st.cases)) if i not in records]
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    executor = (
        "serial"
        if n_workers == 1 and scheduler is None
        else ("dask" if scheduler is not None else "process pool")
    )
    prebuild(st, todo)
    attrs = _attrs(st, meta)
    t_start = time.perf_counter()
    state: dict[str, Any] = {"last": 0.0, "computed": 0, "workers": n_workers}

    def snapshot() -> xr.Dataset:
        session_attrs = {
            "session": session,
            "session_cases": state["computed"],
            "session_resumed": resumed,
            "session_wall_time": time.perf_counter() - t_start,
            "session_executor": executor,
            "session_workers": state["workers"],
        }
        ds = store.dataset(st, records, meta, {**attrs, **session_attrs})
        store.write_atomic(ds, out)
        state["last"] = time.perf_counter()
        return ds

    specs = [
        CaseSpec(
            i,
            st.scene_text,
            str(st.scene_path),
            st.cases[i],
            *_case_settings(meta, st.cases[i]),
            tuple(st.metrics),
            tuple(st.timeseries),
            tuple(float(t) for t in meta.get("times", ())),
        )
        for i in todo
    ]
    statuses = ("ok", "failed", "stopped", "inaccurate", "error")
    counts = {s: sum(r["status"] == s for r in records.values()) for s in statuses}
    pool, forked = _start_workers(specs, executor, n_workers, forkable)
    _first_snapshot(snapshot, pool, executor == "dask")

    class Bar(tqdm):
        monitor_interval = 0  # no tqdm monitor thread, which outlives the bar: later pools fork too

    bar = Bar(
        total=len(st.cases),
        initial=resumed,
        unit="case",
        desc=st.name,
        file=sys.stderr,
        disable=None if progress is None else not progress,
        dynamic_ncols=True,
    )

    def handle(rec: dict[str, Any]) -> None:
        rec["session"] = session
        journal.write(rec)
        records[rec["index"]] = rec
        state["computed"] += 1
        counts[rec["status"]] = counts.get(rec["status"], 0) + 1
        bar.set_postfix(counts, refresh=False)
        bar.update(1)
        if time.perf_counter() - state["last"] > SNAPSHOT_SECONDS:
            snapshot()

    try:
        if not specs:
            pass
        elif scheduler is not None:
            dask_run.run(specs, scheduler, n_workers, handle, st.fingerprint[:16], state, forked, snapshot)
        elif n_workers == 1:
            _serial(specs, handle)
        else:
            _pool(specs, n_workers, handle, pool)
    finally:
        bar.close()
        try:
            ds = snapshot()
        finally:
            if forked is not None:  # after the last snapshot: the study's result does not wait for it
                forked.close()
    if ds.attrs["complete"]:
        journal.remove()
    return ds


def _attrs(st: Study, meta: dict[str, Any]) -> dict[str, Any]:
    return {
        "study_name": st.name,
        "study_description": st.description,
        "study_source": st.source,
        "study_text": st.text,
        "design": st.design,
        "seed": -1 if st.seed is None else st.seed,
        "fingerprint": st.fingerprint,
        "scene_source": str(st.scene_path),
        "scene_text": st.scene_text,
        "parameters": json.dumps(
            [{"name": p.name, "key": p.key, "units": p.unit, "long_name": p.long_name} for p in st.parameters]
        ),
        "fixed_overrides": json.dumps(st.fixed, default=list, sort_keys=True),
        "metrics": json.dumps(st.metrics),
        "timeseries_interval": math.nan if st.interval is None else st.interval,
        "success_criteria": json.dumps(meta["success"], sort_keys=True),
        "algorithm": meta["algorithm"],
        "macro_step": meta["step"],
        "stop_time": meta["stop_time"],
        "versions": json.dumps(meta["versions"])
        if not isinstance(meta["versions"], str)
        else meta["versions"],
        "fmu_sha256": json.dumps(meta["fmu_sha256"])
        if not isinstance(meta["fmu_sha256"], str)
        else meta["fmu_sha256"],
    }
