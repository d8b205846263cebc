"""Study cases as Dask tasks (docs/studies.md, "Running"): a cluster the study starts, or one given.

``scheduler="local"`` on Linux: the worker processes are forked from the study process before
it has any thread (as the process pool's are), so they start in milliseconds with cosim and
distributed imported and warm, and connect to a scheduler the study then starts in-process
(:class:`ForkedCluster`; up in about 0.2 s, against 2-3 s for a ``LocalCluster`` of nannies
whose workers come from the forkserver).  Forked workers have no nanny to restart them: should
every one of them die (a case that crashes its process), the cases left run on a process pool,
which blames and retries as it does for its own workers.  Elsewhere, or when the study process
already has threads, :func:`cosim.study.runner.local_cluster` starts in a thread while this
process runs cases itself.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any

from cosim.errors import CosimError
from cosim.study import runner

POLL_SECONDS = 0.05
"""How often the study looks for finished cases and checks that its forked workers live [s]."""


def _serve(conn: Any, parent: int) -> None:
    """A forked worker process: receive the scheduler's address, then run a single-threaded Dask
    worker with :data:`~cosim.study.runner.QUIET_WORKERS` until the scheduler goes or the study
    process dies (the parent-death signal)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the study's business
    runner._die_with_parent(parent)
    try:
        address = conn.recv()
    except EOFError:  # the study gave up before its scheduler started
        os._exit(0)
    conn.close()
    logging.getLogger("distributed").setLevel(logging.ERROR)
    import dask
    from distributed import Worker

    async def serve() -> None:
        async with Worker(address, nthreads=1, host="127.0.0.1", dashboard=False) as worker:
            await worker.finished()

    with dask.config.set(runner.QUIET_WORKERS):
        asyncio.run(serve())
    os._exit(0)


class ForkedCluster:
    """A scheduler in this process and ``workers`` worker processes forked from it (module docstring)."""

    def __init__(self, workers: int) -> None:
        import distributed  # noqa: F401 - imported before the fork: the workers inherit it

        ctx = multiprocessing.get_context("fork")
        ends = []
        self.procs: list[Any] = []
        for _ in range(workers):
            mine, theirs = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(theirs, os.getpid()), daemon=True)
            proc.start()
            theirs.close()
            ends.append(mine)
            self.procs.append(proc)
        try:
            from distributed import LocalCluster

            self.cluster = LocalCluster(
                n_workers=0, host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR
            )
        except BaseException:
            self.stop_workers()
            raise
        for end in ends:
            end.send(self.cluster.scheduler_address)
            end.close()

    @staticmethod
    def possible() -> bool:
        """Can the workers be forked now (Linux, and no thread in this process yet)?"""
        return sys.platform.startswith("linux") and threading.active_count() == 1

    def alive(self) -> bool:
        return any(p.is_alive() for p in self.procs)

    def stop_workers(self) -> None:
        for proc in self.procs:
            if proc.is_alive():
                proc.terminate()
        for proc in self.procs:
            proc.join(5)

    def close(self) -> None:
        try:
            self.cluster.close()
        finally:
            self.stop_workers()


def run(
    specs: list[runner.CaseSpec],
    scheduler: Any,
    workers: int,
    handle: Callable[[dict[str, Any]], None],
    tag: str,
    state: dict[str, Any],
    forked: ForkedCluster | None = None,
    submitted: Callable[[], object] | None = None,
) -> None:
    """Cases as Dask tasks on ``scheduler`` (``"local"``, an address or a ``distributed.Client``;
    ``forked``: the local cluster the study forked, ``submitted`` called once every case is
    submitted: the study's first snapshot, while the first cases run); ``state["workers"]`` is
    set to the number of workers of the cluster."""
    from distributed import Client

    cluster: Any = forked
    if scheduler == "local" and forked is None:
        cluster, specs = _start_cluster_running_cases(specs, workers, handle)
        if cluster is None:  # every case ran while it started
            state["workers"] = workers
            return
    if cluster is not None:
        client = Client(forked.cluster if forked is not None else cluster)
    elif isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise CosimError(
                f"cannot connect to the Dask scheduler at '{scheduler}': {' '.join(str(exc).split())}"
            ) from None
    else:
        client = scheduler  # a distributed.Client given by the caller
    state["workers"] = workers if cluster is not None else len(client.scheduler_info().get("workers", {}))
    futures: dict[Any, runner.CaseSpec] = {}
    try:
        for spec in specs:
            futures[client.submit(runner.run_case, spec, key=f"cosim-case-{tag}-{spec.index}")] = spec
        if submitted is not None:
            submitted()
        left = _collect(futures, handle, forked)
        if left:  # every forked worker died: the rest on a process pool
            client.cancel(list(futures))
            futures.clear()
            runner._pool(left, workers, handle)
    finally:
        if futures:
            client.cancel(list(futures))
        if client is not scheduler:
            client.close()
        if cluster is not None:
            cluster.close()


def _collect(
    futures: dict[Any, runner.CaseSpec],
    handle: Callable[[dict[str, Any]], None],
    forked: ForkedCluster | None,
) -> list[runner.CaseSpec]:
    """Hand every finished case to ``handle`` as it completes (taken out of ``futures``); returns the
    cases left when every ``forked`` worker has died (none otherwise)."""
    from distributed import as_completed

    done = as_completed(list(futures), with_results=False)
    while futures:
        batch = done.next_batch(block=True) if forked is None else _next(done, forked)
        if batch is None:
            return sorted(futures.values(), key=lambda s: s.index)
        for fut in batch:
            spec = futures.pop(fut)
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the case killed its workers
                rec = runner._failed(spec.index, f"{type(exc).__name__}: {' '.join(str(exc).split())}")
            handle(rec)
    return []


def _next(done: Any, forked: ForkedCluster) -> list[Any] | None:
    """The next finished futures of ``done``, waiting while a forked worker lives; None when none does."""
    while True:
        if not done.is_empty() and done.has_ready():
            return list(done.next_batch(block=False))
        if not forked.alive():
            return None
        time.sleep(POLL_SECONDS)


def _start_cluster_running_cases(
    specs: list[runner.CaseSpec], workers: int, handle: Callable[[dict[str, Any]], None]
) -> tuple[Any, list[runner.CaseSpec]]:
    """Start :func:`~cosim.study.runner.local_cluster` in a thread and run cases here until it is up;
    returns the cluster (None when no case is left: it is then closed) and the cases still to run."""
    box: dict[str, Any] = {}

    def start() -> None:
        try:
            box["cluster"] = runner.local_cluster(workers)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the study's thread
            box["error"] = exc

    starter = threading.Thread(target=start, name="cosim-dask-start", daemon=True)
    starter.start()
    todo = deque(specs)
    while todo and starter.is_alive():
        handle(runner.run_case(todo.popleft()))
    starter.join()
    if "error" in box:
        raise box["error"]
    if not todo:
        box["cluster"].close()
        return None, []
    return box["cluster"], list(todo)


__all__ = ["POLL_SECONDS", "ForkedCluster", "run"]
