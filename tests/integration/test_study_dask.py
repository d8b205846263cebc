"""The Dask cluster a study forks (cosim.study.dask_run.ForkedCluster): fast, warm, cleaned up, and
the cases of workers that all died handed back (they then run on a process pool).

In a fresh interpreter: the workers can only be forked from a process without threads, which a
test session that ran other Dask or pool tests no longer is."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip("distributed", reason="pip install distributed (the project's dependency)")
if not sys.platform.startswith("linux"):
    pytest.skip("forked Dask workers: Linux only", allow_module_level=True)

SCRIPT = r"""
import json, os, sys, time
from types import SimpleNamespace
import distributed
from cosim.study import dask_run

def kill_worker(code):
    os._exit(code)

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
        futures = {client.submit(kill_worker, 3, key=f"kill-{s.index}", pure=False): s for s in specs}
        handled = []
        left = dask_run._collect(futures, handled.append, forked)
        client.cancel(list(futures))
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
