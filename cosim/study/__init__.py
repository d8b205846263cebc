"""Batch studies: :mod:`~cosim.study.schema` (study files: grid, case list, Latin hypercube),
:mod:`~cosim.study.parameters` (one swept parameter: levels, units, overrides),
:mod:`~cosim.study.runner` (:func:`~cosim.study.runner.study`: process pool or Dask, resumable),
:mod:`~cosim.study.worker` (what the forkserver imports once for the workers),
:mod:`~cosim.study.store` (the per-case store and the study dataset) and
:mod:`~cosim.study.feasible` (the feasible design region of a guidance and a hold study).

``cosim.study`` at the top level is the function :func:`cosim.study.runner.study` (the public
entry point); import the modules as ``from cosim.study import runner``."""
