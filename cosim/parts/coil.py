"""The ``coil`` part: an electromagnet's circuit (current and winding temperature) as an FMU.

Scene table: ``drive`` (``"voltage"``: a fixed ``voltage`` [V]; ``"current"``: a current-
controlled driver with set-point ``current`` [A], ceiling ``voltage_max`` [V] and bandwidth
``driver_bandwidth`` [rad/s], by default the ``driver`` parameter set's value; ``"connected"``:
the ``voltage`` input comes from a connection, e.g. a controller ``fmu`` part, and the thermal
state is kept, there being no voltage bound), where it sits
(``mount`` on a finger, or a fixed ``position`` [m] and ``axis``), ``thermal`` (``true``,
``false`` or ``"auto"``: the winding-temperature state may be omitted when a bound shows the
resistance cannot drift by more than ``drift_tolerance``; docs/physics.md, "Thermal-state
omission"), ``limit_policy`` (``flag``, ``stop``, ``cut``) for a negative temperature
margin, and ``core_law`` (``"paper"``: the paper's remanence law; ``"soft_iron"``: the
induced magnetisation of a soft core of the coil's shape; docs/physics.md, "Magnet and
electromagnet moments").  Without the key the parameter file's ``core_law`` applies (a named
choice with its source; default ``"paper"``): the scene key overrides the file.

Report key ``coil = "NAME"``: ``coil_current``, ``coil_temperature``, ``peak_coil_temperature``
and ``min_temperature_margin``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from cosim_models import T_REF
from cosim_models import coil as coil_model
from cosim_models.block import Block
from cosim_models.magnetics import CORE_LAWS, SOFT_IRON

from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.master.settings import LIMIT_POLICIES, LimitMonitor
from cosim.parts.base import (
    COMMON,
    BuildContext,
    LoadParameters,
    PartType,
    parameter_schema,
    series,
    unit_vector,
)

if TYPE_CHECKING:
    from cosim.config.params import ParameterSet

F = Field

DRIVES = ("voltage", "current", "connected")
SCENE = {
    **COMMON,
    "drive": F("str", choices=DRIVES, required=False, default="voltage"),
    "voltage": F("quantity", "V", required=False, doc='the drive voltage (drive = "voltage")'),
    "current": F("quantity", "A", required=False, doc='the driver\'s current set-point (drive = "current")'),
    "driver": F(
        "str",
        required=False,
        default="current_driver",
        doc='the current driver\'s parameter set (drive = "current"): its default bandwidth',
    ),
    "driver_bandwidth": F(
        "quantity", "rad/s", "positive", required=False, doc="default: the driver parameter set's value"
    ),
    "voltage_max": F("quantity", "V", "positive", required=False, doc="the driver's voltage ceiling"),
    "mount": F("str", required=False, default=""),
    "position": F("vector", "m", required=False),
    "axis": F("vector", "1", required=False),
    "thermal": F("any", required=False, default=True, doc='true, false or "auto"'),
    "drift_tolerance": F("float", check="positive", required=False, default=1e-3),
    "limit_policy": F("str", choices=LIMIT_POLICIES, required=False, default="flag"),
    "core_law": F(
        "str",
        choices=CORE_LAWS,
        required=False,
        default=None,
        doc='"paper": the paper\'s core remanence law; "soft_iron": induced, demagnetisation-limited core; '
        "default: the parameter file's core_law",
    ),
}
CORE_LAW = F(
    "str", choices=CORE_LAWS, required=False, default="paper", doc="the core law (default: the paper's)"
)
"""The parameter file's ``core_law`` (``{ value = "soft_iron", source = "..." }``): a named choice."""
PARAMETERS = parameter_schema((*coil_model.PARAMS, *coil_model.GEOMETRY, *SOFT_IRON))
DRIVER_PARAMETERS = parameter_schema(coil_model.DRIVER_PARAMS[:1])
"""The current driver's parameter file (``models/parameters/current_driver.toml``): its default
closed-loop bandwidth; the ceiling ``voltage_max`` is a scene value."""

DRIVER_FMU_VALUES = {"driver_bandwidth": 1000.0, "voltage_max": 12.0}
"""Start values of the driver parameters in the current-driven coil's FMU: neutral values so
that a scene's bandwidth or ceiling (set at instantiation) never rebuilds the FMU."""


def _check_connected(source: str, key: str, part: dict[str, Any]) -> None:
    """``drive = "connected"``: no drive values, and no ``cut`` (the master cuts a fixed input)."""
    for k in ("voltage", "current", "driver_bandwidth", "voltage_max"):
        if part[k] is not None:
            raise InputError(
                source, f"{key}.{k}", 'not with drive = "connected": a connection sets the voltage'
            )
    if part["limit_policy"] == "cut":
        raise InputError(source, f"{key}.limit_policy", 'expected flag or stop with drive = "connected"')


def check(
    source: str, name: str, part: dict[str, Any], parts: dict[str, dict[str, Any]], load: LoadParameters
) -> None:
    """The keys a coil's ``drive`` requires and excludes (docs/scenes.md); a current-driven coil
    without ``driver_bandwidth`` takes its ``driver`` parameter set's; a coil without
    ``core_law`` takes its parameter file's (the scene key overrides the file)."""
    key = f"parts.{name}"
    if part["core_law"] is None:
        part["core_law"] = load(part["parameters"], "coil", source, f"{key}.parameters").choices["core_law"]
    if part["drive"] == "connected":  # the voltage input comes from a connection (e.g. an fmu part)
        _check_connected(source, key, part)
        return
    if part["drive"] == "voltage":
        if part["voltage"] is None:
            raise InputError(source, f"{key}.voltage", "missing required key (a quantity in [V])")
        for k in ("current", "driver_bandwidth", "voltage_max"):
            if part[k] is not None:
                raise InputError(
                    source, f"{key}.{k}", 'only for drive = "current" (this coil is voltage-driven)'
                )
        return
    if part["voltage"] is not None:
        raise InputError(
            source,
            f"{key}.voltage",
            'not with drive = "current": the driver sets the voltage (give current; '
            f"on the command line remove it with --set {key}.voltage=)",
        )
    for k, unit in (("current", "A"), ("voltage_max", "V")):
        if part[k] is None:
            raise InputError(
                source,
                f"{key}.{k}",
                f'missing required key for drive = "current" (a quantity in [{unit}])',
            )
    if part["driver_bandwidth"] is None:
        driver = load(part["driver"], "current_driver", source, f"{key}.driver")
        part["driver_bandwidth"] = driver.values["driver_bandwidth"]


def fmu_block(
    pset: ParameterSet, thermal: bool = True, drive: str = "voltage", core_law: str = "paper"
) -> Block:
    """The coil block an FMU is built from (the parameter file's values)."""
    if drive == "current":
        return coil_model.driven_block(
            {**pset.file_values, **DRIVER_FMU_VALUES}, thermal=thermal, core_law=core_law
        )
    return coil_model.block(pset.file_values, thermal=thermal, core_law=core_law)


def scene_block(pset: ParameterSet, part: dict[str, Any], thermal: bool) -> Block:
    """The coil block with the scene's values (parameter set with overrides, driver settings)."""
    law = part.get("core_law", "paper")
    if part["drive"] == "current":
        driver = {k: float(part[k]) for k in ("driver_bandwidth", "voltage_max")}
        return coil_model.driven_block({**pset.values, **driver}, thermal=thermal, core_law=law)
    return coil_model.block(pset.values, thermal=thermal, core_law=law)


def _relative_drift(values: dict[str, float], rise: float) -> float:
    """Bound [1] on ``ΔR/R`` for a winding temperature rise ``rise`` [K] from ``T_amb``:
    ``α ΔT / (1 + α (T_amb - T_REF))`` (the resistance law of :func:`cosim_models.coil.resistance`)."""
    return values["alpha"] * rise / (1.0 + values["alpha"] * (values["T_amb"] - T_REF))


def thermal_drift_bound(values: dict[str, float], voltage: float, duration: float) -> tuple[float, float]:
    """Upper bounds on the winding temperature rise [K] and the relative resistance drift [1].

    Joule power never exceeds ``P_max = V² / R(T_amb)`` (R grows with T and T
    never falls below T_amb when heating starts from it), so the rise over
    ``duration`` is at most ``min(P_max t / C_th, P_max R_th)`` (adiabatic, or
    the steady state), and ``ΔR/R ≤ α ΔT / (1 + α (T_amb - 293.15 K))``.
    """
    r_amb = coil_model.resistance(values["T_amb"], values["R20"], values["alpha"])
    p_max = voltage**2 / r_amb
    rise = min(p_max * duration / values["C_th"], p_max * values["R_th"])
    drift = _relative_drift(values, rise)
    return rise, drift


def steady_current(part: dict[str, Any], values: dict[str, float]) -> float:
    """Signed steady current [A] of a coil part with the winding at ``T_amb``: ``V / R(T_amb)``
    for a voltage drive; for a current drive the set-point, limited by the ceiling ``V_max / R``."""
    r_amb = coil_model.resistance(values["T_amb"], values["R20"], values["alpha"])
    if part["drive"] == "current":
        i_ref = float(part["current"])
        return float(np.sign(i_ref)) * min(abs(i_ref), float(part["voltage_max"]) / r_amb)
    return float(part["voltage"]) / r_amb


def current_drive_bound(
    values: dict[str, float], current: float, voltage_max: float, duration: float
) -> tuple[float, float]:
    """:func:`thermal_drift_bound` for a current-driven coil (set-point ``current`` [A]).

    From ``i(0) = 0`` the current stays within ``i_max = min(|i_ref|, V_max / R(T_amb))`` (at
    ``i = i_ref`` the driver commands at most ``R i_ref``; at ``i = V_max / R(T_amb)`` already
    ``V - R(T) i <= 0``).  The winding then heats no faster than under the ideal current ``i_max``:
    ``C_th dT/dt <= i_max² R(T) - (T - T_amb) / R_th``, linear in ``T``, so with
    ``κ = (i_max² R20 α - 1/R_th) / C_th`` the rise is at most ``i_max² R(T_amb) (e^{κt} - 1) / (κ C_th)``
    (the ideal-current curve itself, valid for κ >= 0 too: runaway).  The electrical energy the
    driver delivers, at most ``V_max i_max t``, bounds the rise by ``V_max i_max t / C_th`` as well.
    """
    r_amb = coil_model.resistance(values["T_amb"], values["R20"], values["alpha"])
    i_max = min(abs(current), voltage_max / r_amb)
    kappa = (i_max**2 * values["R20"] * values["alpha"] - 1.0 / values["R_th"]) / values["C_th"]
    growth = duration if abs(kappa * duration) < 1e-12 else float(np.expm1(kappa * duration)) / kappa
    rise = min(i_max**2 * r_amb * growth / values["C_th"], voltage_max * i_max * duration / values["C_th"])
    drift = _relative_drift(values, rise)
    return rise, drift


def keep_thermal_state(ctx: BuildContext, name: str, part: dict[str, Any]) -> bool:
    """Keep the coil's thermal state?  Decided from the drift bound (docs/physics.md,
    "Thermal-state omission"); the decision and the bound go into ``ctx.bounds``."""
    request = part["thermal"]
    key = f"parts.{name}.thermal"
    if request not in (True, False, "auto"):
        raise InputError(ctx.src, key, f'expected true, false or "auto", got {request!r}')
    values = ctx.psets[name].values
    if part["drive"] == "connected":  # no bound on a connected voltage: the state stays
        if request is False:
            raise InputError(
                ctx.src, key, 'cannot omit the thermal state with drive = "connected" (no voltage bound)'
            )
        ctx.bounds[f"{name}.thermal_state"] = {
            "decision": "kept: the voltage comes from a connection (no bound)"
        }
        return True
    if part["drive"] == "current":
        rise, drift = current_drive_bound(values, part["current"], part["voltage_max"], ctx.stop_time)
    else:
        rise, drift = thermal_drift_bound(values, abs(part["voltage"]), ctx.stop_time)
    tol = float(part["drift_tolerance"])
    record: dict[str, Any] = {
        "temperature_rise_bound_K": rise,
        "resistance_drift_bound": drift,
        "drift_tolerance": tol,
        "duration_s": ctx.stop_time,
    }
    if request is True:
        record["decision"] = "kept (thermal = true)"
        keep = True
    elif drift <= tol:
        record["decision"] = "omitted: resistance drift bound below drift_tolerance"
        keep = False
    elif request is False:
        raise InputError(
            ctx.src,
            key,
            f"cannot omit the thermal state: over {ctx.stop_time:g} s the resistance may drift by up to "
            f"{drift:.3g} (temperature rise up to {rise:.3g} K), above drift_tolerance {tol:g}",
        )
    else:
        record["decision"] = f"kept: resistance drift bound {drift:.3g} above drift_tolerance {tol:g}"
        keep = True
    ctx.bounds[f"{name}.thermal_state"] = record
    if not keep:
        ctx.omitted.append(f"{name}.thermal_state")
    return keep


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The coil FMU unit, its fixed drive input, its limit monitor and (fixed coils) its pose."""
    if part["mount"]:
        if ctx.scene.parts[part["mount"]]["type"] != "finger":
            raise InputError(ctx.src, f"parts.{name}.mount", "expected the name of a finger part")
    elif part["position"] is not None:
        axis = unit_vector(
            ctx.src, f"parts.{name}.axis", part["axis"] if part["axis"] is not None else [0, 0, 0]
        )
        ctx.pose[name] = (np.asarray(part["position"], dtype=float), axis)
        ctx.fixed_pose.add(name)
        ctx.initial[name] = {"position": list(part["position"]), "axis": axis.tolist()}
    thermal = keep_thermal_state(ctx, name, part)
    block = scene_block(ctx.psets[name], part, thermal)
    ctx.fmu_unit(name, block, fmu_block(ctx.psets[name], thermal, part["drive"], part["core_law"]))
    port = "current_setpoint" if part["drive"] == "current" else "voltage"  # the cut zeroes it
    if part["drive"] != "connected":
        ctx.fixed[(name, port)] = np.array([part[port.removesuffix("_setpoint")]])
    ctx.monitors.append(LimitMonitor(name, "temperature_margin", part["limit_policy"], port))


def report(
    result: Any,
    coil: str,
    spec: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """``coil = "NAME"``: its current and winding temperature, peak temperature, smallest margin."""
    out, units = result.outputs, result.units
    for var, long_name in (
        ("coil_current", "coil current"),
        ("coil_temperature", "coil winding temperature"),
    ):
        key = f"{coil}.{var.removeprefix('coil_')}"
        data_vars[var] = series(out[key], units[key], long_name)
    T = out[f"{coil}.temperature"][:, 0]
    margin = out[f"{coil}.temperature_margin"][:, 0]
    scalars["peak_coil_temperature"] = (float(T.max()), "K", "highest winding temperature")
    scalars["min_temperature_margin"] = (
        float(margin.min()),
        "K",
        "smallest T_limit - T (negative: limit violated)",
    )


PART = PartType(
    name="coil",
    description="an electromagnet: coil circuit with current and winding temperature (model-exchange FMU)",
    scene=SCENE,
    parameters=PARAMETERS,
    parameter_choices={"core_law": CORE_LAW},
    build=build,
    stage=1,
    references=("mount",),
    check=check,
    report_key="coil",
    report_field=F("str", required=False, default=""),
    report=report,
)
