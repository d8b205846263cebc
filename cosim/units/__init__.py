"""Co-simulation units: the protocol the master speaks and every kind of unit.

:mod:`~cosim.units.protocol` (the :class:`Unit` protocol and ports), :mod:`~cosim.units.fmu_me`
(model-exchange FMUs), :mod:`~cosim.units.fmu_cs` (co-simulation FMUs),
:mod:`~cosim.units.native` (CasADi and constant units), :mod:`~cosim.units.fast_cvode` (the
CVODE callback fast path), and the magnetic interaction: :mod:`~cosim.units.magnetics`
(dipole and U-core laws), :mod:`~cosim.units.finite` and :mod:`~cosim.units.finite_map`
(finite-size magnets).
"""

from cosim.units.fmu_me import DEFAULT_RTOL, INTEGRATORS, FmuModelExchangeUnit
from cosim.units.native import CasadiUnit, ConstantUnit
from cosim.units.protocol import Port, Unit, UnitStats, group_ports, ports_from

__all__ = [
    "DEFAULT_RTOL",
    "INTEGRATORS",
    "CasadiUnit",
    "ConstantUnit",
    "FmuModelExchangeUnit",
    "Port",
    "Unit",
    "UnitStats",
    "group_ports",
    "ports_from",
]
