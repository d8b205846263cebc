"""Cost of the fixed-step coupling error estimate (docs/reliability.md): one scene run with the
sampled step doubling (32 samples) and without (``master.error_samples = 0``), side by side.

    .venv/bin/python benchmarks/bench_error_estimate.py [--scene guidance] [--repeat 3] [--stop-time 0.3]

Prints the best CPU time of each (interleaved runs), their ratio, and the estimate.  Asserts nothing about speed.
"""

from __future__ import annotations

import argparse
import time

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.master import apply_scene_settings


def _once(scene: str, samples: int, stop_time: float) -> tuple[float, float]:
    """CPU time [s] of one run (this process: CVODE and the FMUs run in it) and its estimate."""
    sc = scene_mod.load(scene, {"master.algorithm": "gauss-seidel"})
    assembly = builder.assemble(sc, stop_time=stop_time)
    settings = apply_scene_settings(assembly.settings, sc.master)
    settings.stop_time, settings.error_samples = stop_time, samples
    t0 = time.process_time()
    result = builder.simulate(assembly, settings)
    return time.process_time() - t0, float(result.stats.get("coupling_error_estimate", float("nan")))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default="guidance")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--stop-time", type=float, default=0.3)
    a = p.parse_args()
    without, with_, estimate = float("inf"), float("inf"), float("nan")
    for _ in range(a.repeat):  # interleaved, best of each: CPU time, robust on a shared machine
        without = min(without, _once(a.scene, 0, a.stop_time)[0])
        t, estimate = _once(a.scene, 32, a.stop_time)
        with_ = min(with_, t)
    print("| scene | without estimate [CPU s] | with (32 samples) [CPU s] | ratio | estimate |")
    print("|---|---|---|---|---|")
    print(f"| {a.scene} | {without:.3g} | {with_:.3g} | {with_ / without:.3f} | {estimate:.3g} |")


if __name__ == "__main__":
    main()
