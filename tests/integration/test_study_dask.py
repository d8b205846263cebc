"""Study cases as Dask tasks (cosim.study.dask_run): the cluster a study forks (ForkedCluster) is fast,
warm and cleaned up, and hands back the cases of workers that all died (they then run on a process
pool); short cases travel several to a task, and the case whose task fails is found and blamed alone.

The forked cluster in a fresh interpreter: the workers can only be forked from a process without
threads, which a test session that ran other Dask or pool tests no longer is."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from types import SimpleNamespace

import pytest

pytest.importorskip("distributed", reason="pip install distributed (the project's dependency)")
if not sys.platform.startswith("linux"):
    pytest.skip("forked Dask workers: Linux only", allow_module_level=True)

SCRIPT = r"""
import json, os, sys, time
from types import SimpleNamespace
import distributed
from cosim.study import dask_run

def kill_worker(specs):
    os._exit(3)

def imported():
    return "cosim.study.runner" in sys.modules

if __name__ == "__main__":
    possible = dask_run.ForkedCluster.possible()
    t0 = time.perf_counter()
    forked = dask_run.ForkedCluster(2)
    client = distributed.Client(forked.cluster)
    try:
        client.wait_for_workers(2, timeout=30)
        started = time.perf_counter() - t0
        pids = sorted(client.run(os.getpid).values())
        warm = all(client.run(imported).values())
        specs = [SimpleNamespace(index=i) for i in range(3)]
        tasks = dask_run._Tasks(client, "kill", lambda: 2, kill_worker)
        handled = []
        left = tasks.run(specs, handled.append, forked)
        tasks.cancel()
    finally:
        client.close()
        forked.close()
    print(json.dumps({"possible": possible, "started": started, "pids": pids, "me": os.getpid(),
                      "warm": warm, "alive": forked.alive(), "left": [s.index for s in left],
                      "handled": len(handled)}))
"""


def test_forked_workers_start_warm_and_their_cases_come_back_when_they_all_die(tmp_path):
    script = tmp_path / "forked.py"
    script.write_text(SCRIPT)
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    got = json.loads(run.stdout.strip().splitlines()[-1])
    assert got["possible"]  # a fresh interpreter has no thread
    assert len(set(got["pids"])) == 2 and got["me"] not in got["pids"] and got["warm"]
    assert got["started"] < 10.0, got  # a LocalCluster of nannies from the forkserver: 2-3 s of CPU
    assert not got["alive"]  # the first case killed one worker, its retry the other
    assert sorted(got["left"]) == [0, 1, 2] and got["handled"] == 0


CASE_SECONDS = 0.05
"""The wall time the fake cases below report [s]."""


def _fake_cases(specs: list[SimpleNamespace]) -> list[dict[str, object]]:
    """A Dask task of fake cases: case 7 makes its whole task raise (as a worker killed by a case does)."""
    if any(spec.index == 7 for spec in specs):
        raise RuntimeError("boom")
    return [
        {
            "index": s.index,
            "status": "ok",
            "message": "",
            "wall_time": CASE_SECONDS,
            "metrics": {},
            "series": {},
        }
        for s in specs
    ]


def test_short_cases_travel_in_batches_and_the_case_that_fails_its_task_is_blamed_alone() -> None:
    from distributed import Client, LocalCluster

    from cosim.study import dask_run

    specs = [SimpleNamespace(index=i) for i in range(30)]
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        tasks = dask_run._Tasks(client, "fake", lambda: 2, _fake_cases)
        handled: list[dict[str, object]] = []
        assert tasks.run(specs, handled.append) == []
    by_index = {rec["index"]: rec for rec in handled}
    assert len(handled) == 30 and sorted(by_index) == list(range(30))  # every case once
    assert by_index[7]["status"] == "failed" and "RuntimeError: boom" in str(by_index[7]["message"])
    assert all(rec["status"] == "ok" for i, rec in by_index.items() if i != 7)
    # a first wave of single cases (two per worker thread), then the other 26 cut by batch_sizes for
    # the longest case seen, then the cases of the task that raised (cases 4-10), one per task
    second = dask_run.batch_sizes(26, 2, CASE_SECONDS)
    assert tasks.sizes == [1] * 4 + second + [1] * second[0]
    assert second[0] == 7 and max(second) <= dask_run.BATCH_CASES  # 7 = ceil(26 / (2 x 2))
    assert len(tasks.sizes) < 30


@pytest.mark.parametrize("slots", [1, 2, 4])
@pytest.mark.parametrize("case_seconds", [0.0, 0.01, 0.17, 0.5, 2.0])
def test_batch_sizes_cover_every_case_once_and_end_with_single_cases(slots: int, case_seconds: float) -> None:
    from cosim.study import dask_run

    for n in range(60):
        sizes = dask_run.batch_sizes(n, slots, case_seconds)
        assert sum(sizes) == n and all(size >= 1 for size in sizes)
        assert sizes == sorted(sizes, reverse=True)  # large tasks first: the workers finish together
        left = n
        for size in sizes:
            assert size <= math.ceil(left / (2 * slots))  # guided: at most the left cases over 2 x slots
            left -= size
        if case_seconds == 0.0 or case_seconds > dask_run.BATCH_SECONDS:
            assert set(sizes) <= {1}  # cases not known to be short, or long ones: one per task
        else:
            assert max(sizes, default=1) * case_seconds <= dask_run.BATCH_SECONDS
            assert max(sizes, default=1) <= dask_run.BATCH_CASES
        if n:
            assert sizes[-1] == 1
