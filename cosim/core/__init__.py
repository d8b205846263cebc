"""The foundation every layer uses: units of measure, declared schemas, numerics helpers, events.

:mod:`~cosim.core.quantities` (unit parsing and SI conversion), :mod:`~cosim.core.schema`
(:class:`~cosim.core.schema.Field` and validation of data files), :mod:`~cosim.core.algorithms`
(input polynomials, port scales, step-map sensitivities), :mod:`~cosim.core.events` (the one
definition of crossing and contact times).  Nothing here imports another cosim layer.
"""
