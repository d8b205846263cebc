"""Co-simulation units: the protocol the master speaks and every kind of unit.

:mod:`~cosim.units.protocol` (the :class:`Unit` protocol and ports), :mod:`~cosim.units.fmu_me`
(the project's model-exchange FMUs), :mod:`~cosim.units.fmu_me_events` (any model-exchange FMU,
with events), :mod:`~cosim.units.fmu_cs` (co-simulation FMUs), :mod:`~cosim.units.fmu_base` and
:mod:`~cosim.units.fmi_vars` (what the FMU adapters share: ports, types, refusals),
:mod:`~cosim.units.unpack` (the content-addressed unpack cache),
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
