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

Tasks: the first wave is one case per task, two tasks per worker thread (each worker has its next
case at hand when one ends); once a case has finished, the longest case so far sizes the tasks of
all the other cases, submitted at once (a cluster that adapts its size sees the whole study):
several cases to a task when cases are shorter than :data:`BATCH_SECONDS` (at most
:data:`BATCH_CASES`), fewer towards the end so that the workers finish together
(:func:`batch_sizes`).  A task that raises (a case that kills its worker process: Dask's
``KilledWorker``) has its cases run again one per task, so that only the case at fault is recorded
as failed.
"""

from __future__ import annotations

import asyncio
import logging
import math
import multiprocessing
import os
import queue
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
"""How often the study checks, while no case finishes, that its forked workers live [s]."""
BATCH_SECONDS = 1.0
"""The wall time [s] a Dask task may take when cases are shorter: several travel in one task
(:func:`batch_sizes`).  A task costs about 9 ms of CPU in the scheduler, the client and the worker
(measured with 2 forked workers: 30 tasks of sleep(0.15) s); on the example study's 0.17 s cases,
that was 5 % of the machine on 2 cores."""
BATCH_CASES = 8
"""The most cases in one Dask task: a task's cases reach the journal together, when it ends."""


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
        with runner.frozen_heap():
            for _ in range(workers):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(theirs, os.getpid()), daemon=True)
                proc.start()
                theirs.close()
                ends.append(mine)
                self.procs.append(proc)
        try:
            import dask
            from distributed import LocalCluster

            with dask.config.set(runner.QUIET_WORKERS):  # the scheduler's health checks too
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
    ``forked``: the local cluster the study forked, left running for the study to close after its
    last snapshot; ``submitted`` called once the first cases are submitted: the study's first
    snapshot, while they run); ``state["workers"]`` is set to the number of workers of the cluster."""
    from distributed import Client

    cluster: Any = None
    if scheduler == "local" and forked is None:
        cluster, specs = _start_cluster_running_cases(specs, workers, handle)
        if cluster is None:  # every case ran while it started
            state["workers"] = workers
            return
    ours = forked.cluster if forked is not None else cluster  # a cluster this study started
    if ours is not None:
        client = Client(ours)
    elif isinstance(scheduler, str):
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise CosimError(
                f"cannot connect to the Dask scheduler at '{scheduler}': {' '.join(str(exc).split())}"
            ) from None
    else:
        client = scheduler  # a distributed.Client given by the caller
    state["workers"] = workers if ours is not None else len(client.scheduler_info().get("workers", {}))
    tasks = _Tasks(client, tag, (lambda: workers) if ours is not None else (lambda: _threads(client)))
    try:
        left = tasks.run(specs, handle, forked, submitted)
        if left:  # every forked worker died: the rest on a process pool
            tasks.cancel()
            runner._pool(left, workers, handle)
    finally:
        tasks.cancel()
        if client is not scheduler:
            client.close()
        if cluster is not None:
            cluster.close()


def _threads(client: Any) -> int:
    """The number of worker threads of the cluster behind ``client`` (one round trip)."""
    return int(sum(client.nthreads().values()))


def batch_sizes(n: int, slots: int, case_seconds: float) -> list[int]:
    """How ``n`` cases of at most about ``case_seconds`` [s] each are cut into Dask tasks for
    ``slots`` worker threads; the sizes in submission order (they sum to ``n``).

    Guided self-scheduling: a task holds at most the cases left over ``2 x slots`` (so the last
    tasks are single cases and the workers finish together), at most :data:`BATCH_SECONDS` of
    cases and at most :data:`BATCH_CASES`; at least one.  ``case_seconds`` 0 (not known): one case
    per task."""
    cap = min(BATCH_CASES, int(BATCH_SECONDS // case_seconds)) if case_seconds > 0 else 1
    sizes = []
    while n > 0:
        size = max(1, min(cap, math.ceil(n / (2 * max(slots, 1)))))
        sizes.append(size)
        n -= size
    return sizes


def run_batch(specs: list[runner.CaseSpec]) -> list[dict[str, Any]]:
    """A Dask task: the cases ``specs`` one after the other (:func:`cosim.study.runner.run_case`)."""
    return [runner.run_case(spec) for spec in specs]


class _Tasks:
    """The study's cases as Dask tasks on ``client`` (the module docstring, "Tasks").

    ``slots``: how many worker threads the cluster has (asked when a wave is submitted); ``task``:
    the function of a task (a list of cases to a list of records); ``sizes``: the number of cases
    of every task submitted, in order."""

    def __init__(
        self,
        client: Any,
        tag: str,
        slots: Callable[[], int],
        task: Callable[[list[Any]], list[dict[str, Any]]] = run_batch,
    ) -> None:
        self.client, self.tag, self.slots, self.task = client, tag, slots, task
        self.running: dict[Any, list[Any]] = {}
        self.finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self.sizes: list[int] = []

    def submit(self, batch: list[Any]) -> None:
        key = f"cosim-cases-{self.tag}-{batch[0].index}-{len(batch)}"
        fut = self.client.submit(self.task, batch, key=key)
        self.running[fut] = batch
        self.sizes.append(len(batch))
        fut.add_done_callback(self.finished.put)  # called from Dask's callback thread

    def cancel(self) -> None:
        if self.running:
            self.client.cancel(list(self.running))
            self.running.clear()

    def run(
        self,
        specs: list[Any],
        handle: Callable[[dict[str, Any]], None],
        forked: ForkedCluster | None = None,
        submitted: Callable[[], object] | None = None,
    ) -> list[Any]:
        """Run ``specs``, handing every finished case to ``handle``; returns the cases left when every
        ``forked`` worker has died (none otherwise).  Two waves: one case per task, two tasks per
        worker thread; then, once a case has finished (or :data:`BATCH_SECONDS` have passed), all the
        other cases in tasks of :func:`batch_sizes` for the longest case seen so far."""
        rest = deque(specs)
        for _ in range(min(len(rest), 2 * max(self.slots(), 1))):
            self.submit([rest.popleft()])
        if submitted is not None:
            submitted()
        t0, longest = time.perf_counter(), 0.0
        while self.running or rest:
            if rest and (longest > 0 or time.perf_counter() - t0 > BATCH_SECONDS):
                for size in batch_sizes(len(rest), self.slots(), longest):
                    self.submit([rest.popleft() for _ in range(size)])
            try:
                fut = self.finished.get(timeout=POLL_SECONDS)
            except queue.Empty:
                if forked is not None and not forked.alive():
                    left = [spec for batch in self.running.values() for spec in batch] + list(rest)
                    return sorted(left, key=lambda spec: spec.index)
                continue
            batch = self.running.pop(fut, None)
            if batch is None:  # cancelled
                continue
            for rec in self._records(fut, batch):
                if math.isfinite(rec["wall_time"]):
                    longest = max(longest, rec["wall_time"])
                handle(rec)
        return []

    def _records(self, fut: Any, batch: list[Any]) -> list[dict[str, Any]]:
        """The records of a finished task.  A task that raised (``KilledWorker``: its cases killed the
        worker processes that ran them) has its cases submitted again one per task, so that the case
        at fault is found; a single case's task that raised is that case's failure."""
        try:
            return list(fut.result())
        except Exception as exc:  # noqa: BLE001 - whatever the cluster raised for the task
            if len(batch) > 1:
                for spec in batch:
                    self.submit([spec])
                return []
            return [runner._failed(batch[0].index, f"{type(exc).__name__}: {' '.join(str(exc).split())}")]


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


__all__ = ["BATCH_CASES", "BATCH_SECONDS", "POLL_SECONDS", "ForkedCluster", "batch_sizes", "run", "run_batch"]
