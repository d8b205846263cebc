"""The ``fmu`` part: any FMI 2.0 or 3.0 FMU (a user's controller, sensor, pump model) as a part.

Scene table (docs/fmu-parts.md)::

    [parts.ctrl]
    type = "fmu"
    path = "controller.fmu"            # relative to the scene file
    interface = "co-simulation"        # or "model-exchange"; default "auto": CS if offered, else ME
    parameters = { k = { value = 2.0, unit = "V/m" }, enabled = true }   # start values
    inputs = { reference = { value = 3.0, unit = "mm" } }               # unconnected inputs, fixed
    rename = { u_out = "voltage" }     # FMU variable -> port name
    units = { u_out = "V" }            # the unit of a port variable the FMU declares none for
    ignore = ["label"]                 # String/Binary variables to leave out

Every input and output variable is a port (``a_x, a_y, a_z`` group into a 3-vector port) in the
FMU's own unit; connections check sizes and units like for any part.  A start value with a unit
is converted into the variable's unit (a dimension mismatch is an input error); a plain number is
accepted only for a dimensionless variable.  The FMU is checked when the scene is loaded:
features the adapters do not handle faithfully are refused with one line naming the FMU and the
feature (:func:`cosim.units.fmi_vars.check_features`).  Co-simulation FMUs become
:class:`~cosim.units.fmu_cs.FmuCoSimulationUnit`, model-exchange FMUs
:class:`~cosim.units.fmu_me_events.FmuEventUnit` (CVODE with FMI events).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from fmpy import read_model_description

from cosim.core import quantities
from cosim.core.schema import Field
from cosim.errors import CosimError, InputError
from cosim.parts.base import BuildContext, LoadParameters, PartType
from cosim.units.fmi_vars import check_features, port_variables, unit_of
from cosim.units.fmu_base import settable
from cosim.units.fmu_cs import FmuCoSimulationUnit
from cosim.units.fmu_me_events import DEFAULT_RTOL, FmuEventUnit
from cosim.units.unpack import sha256

if TYPE_CHECKING:
    from cosim.assembly.build import BuiltFMU

F = Field
INTERFACES = ("auto", "co-simulation", "model-exchange")

SCENE = {
    "type": F("str"),
    "path": F("str", doc="the .fmu file, relative to the scene file"),
    "interface": F("str", choices=INTERFACES, required=False, default="auto"),
    "parameters": F("table", required=False, default={}, doc="start values by FMU variable name"),
    "inputs": F("table", required=False, default={}, doc="fixed values of unconnected inputs, by port"),
    "rename": F("table", required=False, default={}, doc="FMU variable name -> port name"),
    "units": F("table", required=False, default={}, doc="units of port variables the FMU gives none"),
    "ignore": F("list", required=False, default=[], doc="String/Binary variables left out"),
}


@dataclass(frozen=True)
class UserFMU:
    """A user's FMU file, recorded like a built one (dataset attributes ``fmu_sha256``, ``fmu_files``)."""

    name: str
    path: Path

    @property
    def sha256(self) -> str:
        return sha256(self.path)


def _number(source: str, key: str, raw: Any, unit: str) -> float:
    """A start or input value in the FMU variable's ``unit``: a quantity table or, for a
    dimensionless variable, a plain number (booleans as 1/0)."""
    if isinstance(raw, bool):
        return 1.0 if raw else 0.0
    if isinstance(raw, (int, float)):
        if quantities.parse(unit).dims != quantities.parse("1").dims:
            raise InputError(
                source, key, f'expected {{ value = ..., unit = "{unit}" }} (the FMU variable is in [{unit}])'
            )
        return float(raw)
    if isinstance(raw, dict) and set(raw) <= {"value", "unit", "source"} and "value" in raw and "unit" in raw:
        value = raw["value"]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not isinstance(raw["unit"], str):
            raise InputError(source, key, "expected a number as value and the unit as a string")
        try:
            x = quantities.to_si(float(value), raw["unit"], unit)
        except quantities.UnitError as exc:
            raise InputError(source, key, f"unit mismatch with the FMU variable: {exc}") from None
        if not math.isfinite(x):
            raise InputError(source, key, f"expected a finite number, got {x}")
        return x
    raise InputError(source, key, f'expected a number or {{ value = ..., unit = "{unit}" }}')


def _has_unit(v: Any) -> bool:
    """Does the FMU declare a unit for ``v`` (its own or its declared type's)?"""
    dt = getattr(v, "declaredType", None)
    return bool(v.unit or (dt is not None and getattr(dt, "unit", None)))


def _check_ports(
    source: str, key: str, part: dict[str, Any], md: Any, fmu: str, ignore: tuple[str, ...]
) -> None:
    """``rename`` and ``units`` name inputs or outputs; new names are identifiers, units parse and
    are given only to variables the FMU declares no unit for."""
    ports = {v.name: v for v in port_variables(md, "input", ignore) + port_variables(md, "output", ignore)}
    for old, new in part["rename"].items():
        if old not in ports:
            raise InputError(source, f"{key}.rename.{old}", f"not an input or output of {fmu}")
        if not isinstance(new, str) or not new.isidentifier():
            raise InputError(source, f"{key}.rename.{old}", "expected a port name (letters, digits, _)")
    for var, unit in part["units"].items():
        if var not in ports:
            raise InputError(source, f"{key}.units.{var}", f"not an input or output of {fmu}")
        try:
            quantities.parse(str(unit))
        except quantities.UnitError as exc:
            raise InputError(source, f"{key}.units.{var}", f"expected a unit ({exc})") from None
        if _has_unit(ports[var]):
            raise InputError(source, f"{key}.units.{var}", f"the FMU gives it a unit [{unit_of(ports[var])}]")


def check(
    source: str, name: str, part: dict[str, Any], parts: dict[str, dict[str, Any]], load: LoadParameters
) -> None:
    """Resolve ``path``, read the modelDescription, refuse unsupported features, check every
    start value, input, rename and ignore entry; store the results in ``part``."""
    key = f"parts.{name}"
    path = (Path(source).parent / part["path"]).resolve()
    if not path.is_file():
        raise InputError(source, f"{key}.path", f"FMU file not found: {path}")
    try:
        md = read_model_description(str(path))
    except Exception as exc:  # FMPy raises plain exceptions on unreadable archives
        raise InputError(source, f"{key}.path", f"not a readable FMU ({exc})") from None
    interface = part["interface"]
    if interface == "auto":  # co-simulation when the FMU offers it
        interface = "co-simulation" if md.coSimulation is not None else "model-exchange"
    ignore = tuple(str(v) for v in part["ignore"])
    try:
        check_features(md, f"FMU {path.name}", interface, ignore)
    except CosimError as exc:
        raise InputError(source, key, str(exc)) from None
    variables = {v.name: v for v in md.modelVariables}
    start: dict[str, float] = {}
    for var, raw in part["parameters"].items():
        v = variables.get(var)
        if v is None or not settable(v) or var in ignore:
            raise InputError(
                source,
                f"{key}.parameters.{var}",
                f"not a variable of {path.name} with a settable start value",
            )
        start[var] = _number(source, f"{key}.parameters.{var}", raw, unit_of(v))
    _check_ports(source, key, part, md, path.name, ignore)
    part["fmu_path"] = str(path)
    part["fmu_interface"] = interface
    part["start"] = start


def _fixed_inputs(ctx: BuildContext, name: str, part: dict[str, Any], unit: Any) -> None:
    """The scene's ``inputs``: values of unconnected input ports, in each port's unit."""
    for port, raw in part["inputs"].items():
        key = f"parts.{name}.inputs.{port}"
        if port not in unit.inputs:
            raise InputError(
                ctx.src, key, f"'{name}' has no input '{port}' (inputs: {', '.join(unit.inputs) or 'none'})"
            )
        p = unit.inputs[port]
        values = raw if isinstance(raw, list) else [raw]
        if len(values) != p.size:
            raise InputError(ctx.src, key, f"expected {p.size} values")
        ctx.fixed[(name, port)] = np.array([_number(ctx.src, key, v, p.unit) for v in values])


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """One unit: the FMU through its co-simulation or model-exchange adapter."""
    path = Path(part["fmu_path"])
    ignore = tuple(str(v) for v in part["ignore"])
    rename = {str(k): str(v) for k, v in part["rename"].items()}
    units = {str(k): str(v) for k, v in part["units"].items()}
    unit: FmuCoSimulationUnit | FmuEventUnit
    try:
        if part["fmu_interface"] == "co-simulation":
            unit = FmuCoSimulationUnit(name, path, part["start"], ignore, rename, units)
        else:
            unit = FmuEventUnit(name, path, part["start"], ignore, rename, units)
            unit.rtol = float((ctx.scene.master or {}).get("rtol", DEFAULT_RTOL))
    except CosimError as exc:
        raise InputError(ctx.src, f"parts.{name}", str(exc)) from None
    ctx.units.append(unit)
    ctx.fmus[name] = cast("BuiltFMU", UserFMU(name, path))
    _fixed_inputs(ctx, name, part, unit)


PART = PartType(
    name="fmu",
    description="any FMI 2.0/3.0 FMU (co-simulation or model exchange) from a file",
    scene=SCENE,
    build=build,
    stage=2,
    check=check,
)
