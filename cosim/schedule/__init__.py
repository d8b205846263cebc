"""Optimal current scheduling (docs/scheduling.md): :mod:`~cosim.schedule.optimise` (the
optimal-control problem of a scene's ``[schedule]`` table), :mod:`~cosim.schedule.model` (the
assembly's CasADi blocks flattened into one model), :mod:`~cosim.schedule.nlp` (direct
collocation with IPOPT), :mod:`~cosim.schedule.report` (the schedule dataset) and
:mod:`~cosim.schedule.replay` (the schedule replayed through the co-simulation and verified)."""
