"""Study throughput: cases per minute with 1 and 2 workers, and the parallel efficiency.

Runs a study (default: the example ``studies/guidance_current_offset.toml``, 30 cases of 0.3 s)
from scratch with each worker count into a temporary directory, checks that every run gives
the same metrics, bit for bit, and prints a markdown table (also written to
``benchmarks/results_study.md``).

    .venv/bin/python benchmarks/bench_study.py                 # serial, pool and Dask, once each
    .venv/bin/python benchmarks/bench_study.py --workers 1 2 --repeat 2 --scheduler local

The wall time is what ``cosim study`` takes apart from importing cosim: loading and
checking the study, the two-step run of the base scene, starting the workers (the pool forks
them from the study process), the cases and writing the files.  Dask runs twice: ``local``
starts its cluster for the study, in a fresh interpreter as ``cosim study --scheduler local``
does (warmed like this process: the scene run once, distributed imported; so its workers are
forked, cosim.study.dask_run; the start is timed); ``cluster`` runs on a LocalCluster of
nannies started before the timer
(``scheduler=Client(cluster)``, the way one uses a running cluster).  Parallel efficiency
E(n) = rate(n) / (n x rate(1)).  With n workers on n cores, E < 1 comes from starting the
workers, the last cases finishing while a worker waits, and cores shared with other jobs.
Not a test: it asserts nothing about speed. The machine may be shared with other jobs: the
control row (two independent 1-worker studies at once, no runner involved) shows what two
processes get out of it at the time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import cosim
from cosim.study import runner
from cosim.study.schema import load

ROOT = Path(__file__).resolve().parents[1]
CHILD = (
    "import sys, time, cosim\n"
    "from cosim.study.schema import load\n"
    "if __name__ == '__main__':\n"
    "    import distributed  # as warm as the benchmark's own process: the scene run, the imports\n"
    "    cosim.run(load(sys.argv[1]).scene_path, stop_time=1e-3)\n"
    "    t = time.perf_counter()\n"
    "    sched = None if sys.argv[4] == '-' else sys.argv[4]\n"
    "    cosim.study(sys.argv[1], out=sys.argv[2], workers=int(sys.argv[3]), scheduler=sched, progress=False)\n"
    "    print(time.perf_counter() - t)\n"
)


def in_fresh_process(study: str, out: str, workers: int, scheduler: str | None) -> float:
    """The study run by ``cosim.study`` in a new interpreter (as ``cosim study`` runs it: no thread
    yet, so a local Dask cluster's workers are forked; cosim's import not timed); its wall time [s]."""
    cmd = [sys.executable, "-c", CHILD, study, out, str(workers), scheduler or "-"]
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode:
        raise SystemExit(f"a study in a fresh process failed: benchmark invalid\n{run.stderr[-2000:]}")
    return float(run.stdout.strip().splitlines()[-1])


def side_by_side(study: str, tmp: str, tag: str, k: int = 2) -> float:
    """The control: k independent 1-worker studies started together; the longest one's time.

    k x n cases in that time is what k processes on this machine can do, without any runner:
    the ceiling for a k-worker pool."""
    outs = [str(Path(tmp) / f"side-{tag}-{i}.h5") for i in range(k)]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, study, out, "1", "-"], stdout=subprocess.PIPE, text=True
        )
        for out in outs
    ]
    times = [float(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    if any(p.returncode for p in procs):
        raise SystemExit("a side-by-side study failed: benchmark invalid")
    return max(times)


EXECUTORS = {
    "local": "dask, local cluster started by the study (a fresh process, as `cosim study` runs)",
    "cluster": "dask, LocalCluster started before",
}
Config = tuple[int, str | None]  # (workers, Dask scheduler or None for the process pool / in process)


def _arguments() -> argparse.Namespace:
    """The command-line options."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies" / "guidance_current_offset.toml"))
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs per worker count (interleaved; best kept)")
    ap.add_argument(
        "--scheduler",
        nargs="*",
        default=["local", "cluster"],
        help="Dask runs: 'local' (a LocalCluster per study), 'cluster' (one started before timing), "
        "an address; none: no Dask",
    )
    ap.add_argument("--no-control", action="store_true", help="skip two 1-worker studies side by side")
    ap.add_argument("--output", default=str(ROOT / "benchmarks" / "results_study.md"))
    return ap.parse_args()


def _check_run(ds: Any, st: Any, reference: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """Stop unless every case of the study dataset ``ds`` is ok and its metrics equal ``reference``
    bit for bit (when given); returns the metrics of ``ds``."""
    n = len(st.cases)
    if ds.attrs["n_ok"] != n:
        bad = [str(m) for m in ds["message"].values.reshape(-1) if m]
        raise SystemExit(f"{n - ds.attrs['n_ok']} cases not ok ({bad[:1]}): benchmark invalid")
    metrics = {m: ds[m].values for m in st.metrics}
    if reference is None:
        reference = metrics
    for m in st.metrics:
        if not np.array_equal(reference[m], metrics[m], equal_nan=True):
            raise SystemExit(f"{m} differs between runs: benchmark invalid")
    return reference


def _time_runs(
    args: argparse.Namespace, st: Any, configs: list[Config]
) -> tuple[dict[Config, list[float]], dict[Config, float], list[float], list[float]]:
    """Run the study ``args.repeat`` times with each configuration (interleaved) into a temporary
    directory, and the side-by-side control after each round unless ``--no-control``.

    Returns (wall times [s] per configuration, mean wall time per case [s] of each one's best run,
    1-min load averages before and after each run, control times [s])."""
    times: dict[Config, list[float]] = {c: [] for c in configs}
    per_case: dict[Config, float] = {}
    reference = None
    loads = [os.getloadavg()[0]]
    control: list[float] = []
    clusters: dict[int, Any] = {}  # started before the first "cluster" run, not timed
    clients: dict[int, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(args.repeat):
            for w, sched in configs:
                out = Path(tmp) / f"w{w}-{sched or 'pool'}-{rep}.h5"
                t0 = time.perf_counter()
                if sched == "cluster" and w not in clients:
                    from distributed import Client

                    clusters[w] = runner.local_cluster(w)
                    clients[w] = Client(clusters[w])
                if sched == "local":  # as `cosim study --scheduler local` runs: a fresh process
                    wall = in_fresh_process(args.study, str(out), w, sched)
                    from cosim.assembly import results

                    ds = results.read(out)
                else:
                    target = clients[w] if sched == "cluster" else sched
                    ds = cosim.study(args.study, out=out, workers=w, scheduler=target, progress=False)
                    wall = time.perf_counter() - t0
                if wall < min(times[(w, sched)], default=np.inf):
                    per_case[(w, sched)] = float(np.nanmean(ds["wall_time"].values))  # of the best run
                times[(w, sched)].append(wall)
                loads.append(os.getloadavg()[0])
                label = sched or ("process pool" if w > 1 else "in process")
                print(f"{w} worker(s), {label}: {wall:.1f} s, load average {loads[-1]:.1f}", file=sys.stderr)
                reference = _check_run(ds, st, reference)
            if not args.no_control:
                control.append(side_by_side(args.study, tmp, str(rep)))
                loads.append(os.getloadavg()[0])
                print(f"control, 2 x 1 worker side by side: {control[-1]:.1f} s", file=sys.stderr)
    for w in clusters:
        clients[w].close()
        clusters[w].close()
    return times, per_case, loads, control


def _rows(
    times: dict[Config, list[float]], per_case: dict[Config, float], control: list[float], n: int
) -> list[str]:
    """The markdown table rows: best wall time, rate, mean case time and parallel efficiency
    per configuration (efficiency against the first configuration if it has one worker), and
    the control row."""
    configs = list(times)
    base = min(times[configs[0]])
    rate1 = 60 * n / base if configs[0][0] == 1 else None
    rows = []
    for (w, sched), ts in times.items():
        best = min(ts)
        rate = 60 * n / best
        eff = f"{rate / (w * rate1):.2f}" if rate1 else "-"
        executor = (
            EXECUTORS.get(sched or "", f"dask ({sched})")
            if sched
            else ("process pool" if w > 1 else "in process")
        )
        rows.append(f"| {w} | {executor} | {best:.1f} | {rate:.1f} | {per_case[(w, sched)]:.2f} | {eff} |")
    if control and rate1:
        best = min(control)
        rate = 60 * 2 * n / best
        rows.append(
            f"| 2 | control: two 1-worker studies side by side | {best:.1f} | {rate:.1f} | - | "
            f"{rate / (2 * rate1):.2f} |"
        )
    return rows


def _report(
    args: argparse.Namespace,
    st: Any,
    times: dict[Config, list[float]],
    rows: list[str],
    loads: list[float],
    control: list[float],
) -> str:
    """The markdown report: the study and machine, the table and every timed run."""
    n = len(st.cases)
    runs = {
        f"{w} {s or ('pool' if w > 1 else 'in process')}": [round(t, 2) for t in ts]
        for (w, s), ts in times.items()
    }
    if control:
        runs["control 2 x 1"] = [round(t, 2) for t in control]
    return "\n".join(
        [
            f"Study `{Path(args.study).name}`: {n} cases ({st.design} {' x '.join(map(str, st.shape))}), "
            f"stop time {st.master.get('stop_time', 'of the scene')} s; best of {args.repeat}; "
            f"{os.cpu_count()} CPUs, 1-min load average {min(loads):.1f}-{max(loads):.1f} (before and after each run; "
            f"other jobs on the machine count); Python {platform.python_version()}.",
            "",
            "| workers | executor | wall time [s] | cases / min | mean wall time per case [s] | parallel efficiency |",
            "|---:|---|---:|---:|---:|---:|",
            *rows,
            "",
            "Every run gave the same metrics, bit for bit. The control row runs the study twice at once in "
            "two independent processes without any runner (2n cases in that wall time): the most that "
            "two processes get out of this machine at the time, the ceiling for the 2-worker pool.",
            f"All timed runs [s]: {json.dumps(runs)}",
        ]
    )


def main() -> int:
    args = _arguments()
    st = load(args.study)
    n = len(st.cases)
    configs: list[Config] = [(w, None) for w in args.workers]
    configs += [(w, sched) for sched in args.scheduler for w in args.workers if w > 1]
    cosim.run(st.scene_path, stop_time=1e-3)  # FMUs built before anything is timed
    times, per_case, loads, control = _time_runs(args, st, configs)
    text = _report(args, st, times, _rows(times, per_case, control, n), loads, control)
    print(text)
    Path(args.output).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
