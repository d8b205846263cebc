"""Inverse design (docs/design.md): which magnet, coil and current make a scene succeed over an
uncertainty region, within the thermal, voltage, mass and size limits.

:mod:`~cosim.design.spec` (the spec file), :mod:`~cosim.design.catalogue` (grades, sizes, wire
gauges, insulation classes), :mod:`~cosim.design.criterion` (the capture criterion),
:mod:`~cosim.design.optimise` (the CasADi + IPOPT NLP), :mod:`~cosim.design.search` (catalogue
enumeration, rounding, Pareto fronts), :mod:`~cosim.design.verify` (scenes, parameter sets and
co-simulation through the study runner), :mod:`~cosim.design.baseline` (the paper's design),
:mod:`~cosim.design.report` (dataset and figure), :mod:`~cosim.design.run` (:func:`design`).

``cosim.design`` at the top level is the function :func:`cosim.design.run.design`; import the
modules as ``from cosim.design import spec``."""
