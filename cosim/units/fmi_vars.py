"""An FMU's variables as the master's real ports, and the features an FMU unit refuses.

The master's ports carry float64 values.  FMI 2.0 and 3.0 variables of other types are mapped
onto them with a stated conversion (docs/fmu-parts.md, "Port types"):

=================  ==================================  ======================================
FMI type           output -> port                      port -> input
=================  ==================================  ======================================
Real, Float64      as is                               as is
Float32            widened to float64 (exact)          rounded to the nearest float32
Int8 ... UInt64,   the integer as float64 (exact up    rounded to the nearest integer (half
Integer,           to 2**53)                           to even); out of the type's range is
Enumeration                                            a SimulationError
Boolean            1.0 (true) or 0.0 (false)           true iff the rounded value is not 0
String, Binary     refused by name (or left out with the part's ``ignore`` list)
Clock              refused by name
=================  ==================================  ======================================

:func:`check_features` refuses at load, with one line naming the FMU and the feature,
everything the FMU units do not handle faithfully.  :class:`PortIO` reads and writes a set of
scalar variables through the FMU's C functions directly (one call per FMI type).
"""

from __future__ import annotations

import ctypes
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.core import quantities
from cosim.errors import CosimError, SimulationError

REAL = ("Real", "Float64")
FLOAT32 = ("Float32",)
INT_RANGES: dict[str, tuple[int, int]] = {
    "Int8": (-(2**7), 2**7 - 1),
    "UInt8": (0, 2**8 - 1),
    "Int16": (-(2**15), 2**15 - 1),
    "UInt16": (0, 2**16 - 1),
    "Int32": (-(2**31), 2**31 - 1),
    "UInt32": (0, 2**32 - 1),
    "Int64": (-(2**63), 2**63 - 1),
    "UInt64": (0, 2**64 - 1),
    "Integer": (-(2**31), 2**31 - 1),  # FMI 2.0 fmi2Integer is a C int
}
"""The value range of each FMI integer type (FMI 2.0 Enumeration is an Integer, FMI 3.0 an Int64)."""
BOOLEAN = ("Boolean",)
REFUSED_TYPES = ("String", "Binary", "Clock")
"""Types with no real-valued meaning: refused by name (String and Binary may be ignored)."""
IGNORABLE = ("String", "Binary")

_C_TYPES: dict[str, Any] = {
    "Float64": ctypes.c_double,
    "Float32": ctypes.c_float,
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
    "Boolean3": ctypes.c_bool,  # fmi3Boolean
    "Real": ctypes.c_double,
    "Integer": ctypes.c_int,
    "Boolean2": ctypes.c_int,  # fmi2Boolean
}


def fmi_type(v: Any, version: str) -> str:
    """The FMI type of variable ``v`` as the C API names it (Enumeration -> its integer type)."""
    if v.type == "Enumeration":
        return "Integer" if version == "2.0" else "Int64"
    return str(v.type)


def unit_of(v: Any) -> str:
    """The unit of variable ``v``: its own, else its declared type's, else ``"1"``."""
    if v.unit:
        return str(v.unit)
    dt = getattr(v, "declaredType", None)
    if dt is not None and getattr(dt, "unit", None):
        return str(dt.unit)
    return "1"


def _refuse(label: str, feature: str) -> CosimError:
    return CosimError(f"{label}: {feature} is not supported")


def check_features(md: Any, label: str, interface: str, ignore: Iterable[str] = ()) -> None:
    """Refuse (one-line :class:`~cosim.errors.CosimError`) every feature the FMU units do not
    handle: FMI versions other than 2.0/3.0, a missing interface, clocks, arrays, String/Binary
    ports not ignored, port units cosim cannot read."""
    version = str(md.fmiVersion)
    if version not in ("2.0", "3.0"):
        raise _refuse(label, f"FMI version {version} (expected 2.0 or 3.0)")
    impl = md.modelExchange if interface == "model-exchange" else md.coSimulation
    if impl is None:
        raise _refuse(label, f"the {interface} interface (the FMU does not provide it)")
    ignored = set(ignore)
    names = {v.name for v in md.modelVariables}
    for name in sorted(ignored - names):
        raise _refuse(label, f"ignoring variable '{name}' (it does not exist)")
    for v in md.modelVariables:
        _check_variable(v, label, ignored)


def _check_variable(v: Any, label: str, ignored: set[str]) -> None:
    """Refuse a clock, an array, a String/Binary port not ignored, or a port unit cosim cannot read."""
    if v.type == "Clock" or getattr(v, "clocks", None):
        raise _refuse(label, f"clock variable '{v.name}' (clocks and clocked partitions)")
    if v.causality not in ("input", "output", "parameter"):
        return
    if getattr(v, "dimensions", None):
        raise _refuse(label, f"array variable '{v.name}' (FMI 3.0 arrays)")
    if v.type in IGNORABLE:
        if v.name not in ignored:
            raise _refuse(
                label, f"{v.type} {v.causality} '{v.name}' (list it in the part's 'ignore' to leave it out)"
            )
        return
    if v.name in ignored and v.causality != "parameter":
        raise _refuse(label, f"ignoring the {v.type} {v.causality} '{v.name}' (only String/Binary)")
    if v.causality in ("input", "output"):
        try:
            quantities.parse(unit_of(v))
        except quantities.UnitError:
            raise _refuse(label, f"the unit '{unit_of(v)}' of port '{v.name}'") from None


def port_variables(md: Any, causality: str, ignore: Iterable[str] = ()) -> list[Any]:
    """The model variables of ``causality`` that become ports (String/Binary ones ignored)."""
    skip = set(ignore)
    return [v for v in md.modelVariables if v.causality == causality and v.name not in skip]


@dataclass(frozen=True)
class _Group:
    """Scalars of one FMI type: their value references, positions in the port vector and buffer."""

    ctype: str
    vrs: Any
    index: np.ndarray
    buf: Any
    get: Any
    set: Any
    names: tuple[str, ...]


class PortIO:
    """Read/write the scalars ``variables`` (in vector order) of an instantiated FMPy FMU.

    One raw C call per FMI type; an error status is a :class:`~cosim.errors.SimulationError`."""

    def __init__(self, fmu: Any, variables: list[Any], version: str, unit: str) -> None:
        self.n = len(variables)
        self.unit = unit
        self._comp = fmu.component
        prefix = "fmi2" if version == "2.0" else "fmi3"
        by_type: dict[str, list[int]] = {}
        for k, v in enumerate(variables):
            by_type.setdefault(fmi_type(v, version), []).append(k)
        self.groups: list[_Group] = []
        for t, idx in by_type.items():
            key = t + ("2" if version == "2.0" else "3") if t == "Boolean" else t
            ct = _C_TYPES[key]
            vrs = (ctypes.c_uint32 * len(idx))(*[variables[k].valueReference for k in idx])
            self.groups.append(
                _Group(
                    t,
                    vrs,
                    np.array(idx, dtype=np.intp),
                    (ct * len(idx))(),
                    getattr(fmu.dll, f"{prefix}Get{t}"),
                    getattr(fmu.dll, f"{prefix}Set{t}"),
                    tuple(variables[k].name for k in idx),
                )
            )
        self._v3 = version == "3.0"
        only = self.groups[0] if len(self.groups) == 1 and self.groups[0].ctype in REAL else None
        self._real = only  # the fast path: every scalar a Float64/Real
        self._out = np.zeros(self.n)
        self._view = np.ctypeslib.as_array(only.buf) if only is not None else None

    def _call(self, fn: Any, g: _Group, what: str, t: float) -> None:
        n = len(g.index)
        st = fn(self._comp, g.vrs, n, g.buf, n) if self._v3 else fn(self._comp, g.vrs, n, g.buf)
        if st > 1:
            names = ", ".join(g.names[:4]) + (", ..." if len(g.names) > 4 else "")
            raise SimulationError(self.unit, names, t, f"FMU status {st} in {what} ({g.ctype})")

    def read(self, t: float = float("nan")) -> np.ndarray:
        """The scalars as float64 (a new array)."""
        g = self._real
        if g is not None:
            self._call(g.get, g, "get", t)
            return np.array(g.buf)
        out = self._out
        for g in self.groups:
            self._call(g.get, g, "get", t)
            out[g.index] = (
                np.array(g.buf, dtype=float) if g.ctype not in BOOLEAN else [float(b) for b in g.buf]
            )
        return out.copy()

    def read_into(self, out: np.ndarray, t: float = float("nan")) -> None:
        """The scalars written into ``out`` (float64, length ``n``) without a new array."""
        g = self._real
        if g is None or self._view is None:
            out[:] = self.read(t)
            return
        n = len(g.index)
        st = g.get(self._comp, g.vrs, n, g.buf, n) if self._v3 else g.get(self._comp, g.vrs, n, g.buf)
        if st > 1:
            self._call(g.get, g, "get", t)  # raises with the names
        out[:] = self._view

    def write(self, u: np.ndarray, t: float = float("nan")) -> None:
        """Write the float64 vector ``u`` with each type's conversion (module docstring)."""
        g = self._real
        if g is not None:
            g.buf[:] = u.tolist()
            self._call(g.set, g, "set", t)
            return
        for g in self.groups:
            vals = u[g.index]
            if g.ctype in REAL or g.ctype in FLOAT32:
                g.buf[:] = vals.tolist()  # ctypes rounds float64 to the nearest float32
            else:
                r = np.rint(vals)
                if g.ctype in BOOLEAN:
                    g.buf[:] = [bool(x != 0.0) for x in r]
                else:
                    lo, hi = INT_RANGES[g.ctype]
                    bad = ~np.isfinite(r) | (r < lo) | (r > hi)
                    if bad.any():
                        k = int(np.argmax(bad))
                        raise SimulationError(
                            self.unit, g.names[k], t, f"value {vals[k]} outside the range of {g.ctype}"
                        )
                    g.buf[:] = [int(x) for x in r]
            self._call(g.set, g, "set", t)


def conversion(v: Any) -> str:
    """How ``v``'s values reach the master (the table of the module docstring, one phrase)."""
    t = str(v.type)
    if t in REAL:
        return "float64"
    if t in FLOAT32:
        return "float32 (inputs rounded to the nearest float32)"
    if t in BOOLEAN:
        return "boolean (1.0 / 0.0; inputs true iff rounded value != 0)"
    return f"{t} (inputs rounded to the nearest integer)"


__all__ = [
    "BOOLEAN",
    "FLOAT32",
    "INT_RANGES",
    "REAL",
    "REFUSED_TYPES",
    "PortIO",
    "check_features",
    "conversion",
    "fmi_type",
    "port_variables",
    "unit_of",
]
