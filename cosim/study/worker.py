"""What a study worker process imports before its first case (docs/studies.md, "Workers").

The process pool and a Dask LocalCluster fork their workers from a forkserver (on platforms that
have one) that imports this module once: every worker then starts with cosim, numpy, xarray and
the modules xarray loads on first use already imported, instead of paying about 1.5 s of imports
and 0.5 s of first-case warm-up each (on a 0.2-0.5 s case, that start-up decided the parallel
efficiency).  Importing this module has one side effect: :func:`warm_up`.
"""

from __future__ import annotations

import os

import numpy as np
import xarray as xr

from cosim.study import runner


def warm_up() -> None:
    """Build and reduce a one-element dataset: xarray imports its duck-array modules (dask.array
    among them, about 0.4 s) on the first dataset a process builds, which would otherwise be
    each worker's first case."""
    ds = xr.Dataset({"x": ("time", np.zeros(1))}, coords={"time": np.zeros(1)})
    float(ds["x"].max())


def dask_setup(worker: object) -> None:
    """Dask's preload hook (:func:`~cosim.study.runner.local_cluster` passes this module as the workers'
    ``preload``): the worker process dies the moment the process that started it does (the forkserver,
    which exits with the study, or the study itself), like the pool's workers."""
    runner._die_with_parent(os.getppid())


FORKSERVER_PARENT = "COSIM_FORKSERVER_PARENT"
"""Environment variable: the pid of the study process that started the forkserver (set by
:func:`cosim.study.runner._forkserver`)."""

if os.environ.get(FORKSERVER_PARENT) == str(os.getppid()):  # the forkserver (or a spawned worker)
    runner._die_with_parent(os.getppid())  # it goes with the study, and its workers with it
warm_up()

__all__ = ["dask_setup", "runner", "warm_up"]
