"""The co-simulation master: coupling algorithms over units that speak :class:`cosim.units.Unit`.

:mod:`~cosim.master.master` (:class:`Master`: Jacobi, Gauss-Seidel, extrapolation, iterated and
Newton coupling), :mod:`~cosim.master.settings` (:class:`MasterSettings`, the algorithm list),
:mod:`~cosim.master.adaptive` (the adaptive macro step), :mod:`~cosim.master.global_tolerance`
(global error control by re-integration: the entry point :func:`run`).
"""

from cosim.master.master import Master, Result
from cosim.master.settings import (
    ALGORITHMS,
    LIMIT_POLICIES,
    TOLERANCE_CONTROLS,
    Connection,
    LimitMonitor,
    MasterSettings,
    apply_scene_settings,
)

__all__ = [
    "ALGORITHMS",
    "LIMIT_POLICIES",
    "TOLERANCE_CONTROLS",
    "Connection",
    "LimitMonitor",
    "Master",
    "MasterSettings",
    "Result",
    "apply_scene_settings",
]
