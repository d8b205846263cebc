"""Scene -> units and connections -> master -> dataset: the front door ``run``.

Only the parts a scene lists are built and instantiated.  Part types:

* ``finger``: the finger FMU (:mod:`cosim_models.finger`); the masses of the
  coils mounted on it load its tip node; it starts at its static equilibrium
  under pressure and gravity (coil off) unless ``initial = "straight"``;
* ``coil``: the coil FMU (:mod:`cosim_models.coil`), voltage-driven, or
  (``drive = "current"``) behind a current driver with a bandwidth and a
  voltage ceiling (:func:`cosim_models.coil.driven_block`);
* ``permanent_magnet``: a fixed magnet (a constant unit), placed at
  ``position`` or at ``offset`` from another element's initial position;
* ``magnetics``: the native magnetic-interaction unit
  (:mod:`cosim.magnetic_block`).
"""

from __future__ import annotations

import dataclasses
import platform
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import STANDARD_GRAVITY
from cosim_models import coil as coil_model
from cosim_models import finger as finger_model
from cosim_models import plate as plate_model
from cosim_models.magnetics import cylinder_volume, permanent_magnet_moment

from . import build, global_tolerance, params
from .adapters import ConstantUnit, FmuModelExchangeUnit, Unit, ports_from
from .build import CASADI_VERSION
from .errors import CosimError, InputError
from .magnetic_block import Element, Law, magnetics_unit
from .master import Connection, LimitMonitor, MasterSettings, Result, apply_scene_settings
from .quantities import compatible
from .scene import Scene


@dataclass
class Assembly:
    """What a scene turns into: units, connections, fixed inputs, provenance."""

    scene: Scene
    units: list[Unit]
    connections: list[Connection]
    fixed_inputs: dict[tuple[str, str], np.ndarray]
    settings: MasterSettings
    fmus: dict[str, build.BuiltFMU] = field(default_factory=dict)
    parameter_sets: dict[str, params.ParameterSet] = field(default_factory=dict)
    initial: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    omitted_parts: list[str] = field(default_factory=list)
    omission_bounds: dict[str, dict[str, Any]] = field(default_factory=dict)
    monitors: list[LimitMonitor] = field(default_factory=list)
    blocks: dict[str, Any] = field(default_factory=dict)
    """The CasADi :class:`~cosim_models.block.Block` of every FMU unit, with the scene's
    parameter values (``p0``) and initial states (``x0``): the same equations as the FMU."""


def _finger_values(scene: Scene, name: str, pset: params.ParameterSet, tip_mass: float) -> dict[str, float]:
    part = scene.parts[name]
    v = dict(pset.values)
    v["tip_mass"] = tip_mass
    for c, val in zip("xyz", part["base"], strict=True):
        v[f"base_{c}"] = val
    v["base_yaw"] = part["base_yaw"]
    for c, val in zip("xyz", scene.scene["gravity"], strict=True):
        v[f"gravity_{c}"] = val
    axis = np.asarray(part["axis_local"], dtype=float)
    norm = float(np.linalg.norm(axis))
    if norm == 0:
        raise InputError(scene.source, f"parts.{name}.axis_local", "expected a non-zero vector")
    for c, val in zip("xyz", axis / norm, strict=True):
        v[f"axis_local_{c}"] = float(val)
    return v


def _file_values(pset: params.ParameterSet) -> dict[str, float]:
    """The parameter file's own values (without scene overrides)."""
    if not pset.overrides:
        return dict(pset.values)
    return dict(params.load(str(pset.path), pset.kind).values)


def finger_fmu_block(pset: params.ParameterSet) -> Any:
    """The finger block an FMU is built from: the parameter file's values and a
    neutral placement (scene values are set as FMU parameters at instantiation,
    so placing, loading or re-parameterising a finger never rebuilds its FMU)."""
    v = _file_values(pset)
    v.update(tip_mass=0.0, base_x=0.0, base_y=0.0, base_z=0.0, base_yaw=0.0)
    v.update(gravity_x=0.0, gravity_y=0.0, gravity_z=-STANDARD_GRAVITY)
    v.update(axis_local_x=0.0, axis_local_y=0.0, axis_local_z=-1.0)
    return finger_model.block(v, int(round(v["segments"])))


DRIVER_FMU_VALUES = {"driver_bandwidth": 1000.0, "voltage_max": 12.0}
"""Start values of the driver parameters in the current-driven coil's FMU: neutral values so
that a scene's bandwidth or ceiling (set at instantiation) never rebuilds the FMU."""


def coil_fmu_block(pset: params.ParameterSet, thermal: bool = True, drive: str = "voltage") -> Any:
    """The coil block an FMU is built from (the parameter file's values)."""
    if drive == "current":
        return coil_model.driven_block({**_file_values(pset), **DRIVER_FMU_VALUES}, thermal=thermal)
    return coil_model.block(_file_values(pset), thermal=thermal)


def coil_scene_block(pset: params.ParameterSet, part: dict[str, Any], thermal: bool) -> Any:
    """The coil block with the scene's values (parameter set with overrides, driver settings)."""
    if part["drive"] == "current":
        driver = {k: float(part[k]) for k in ("driver_bandwidth", "voltage_max")}
        return coil_model.driven_block({**pset.values, **driver}, thermal=thermal)
    return coil_model.block(pset.values, thermal=thermal)


def finger_equilibrium(block: Any, n: int, pressure: float) -> np.ndarray:
    """Static equilibrium states (angles, zero rates) at ``pressure`` [Pa], no external load."""
    static = finger_model.static_function(n)
    q = ca.SX.sym("q", 2 * n)
    u = ca.DM([pressure, 0, 0, 0, 0, 0, 0])
    p = ca.DM(block.p0)
    residual = ca.Function("r", [q], [static(q, u, p)])
    solver = ca.rootfinder(
        "eq", "newton", residual, {"abstol": 1e-13, "max_iter": 100, "error_on_fail": True}
    )
    names = block.names("params")
    q_rest = np.concatenate([np.full(n, block.p0[names.index("bend_per_pressure")] * pressure), np.zeros(n)])
    try:
        q0 = np.asarray(solver(q_rest)).reshape(-1)
    except RuntimeError as exc:
        raise CosimError(f"finger equilibrium at {pressure:g} Pa not found: {exc}") from None
    return np.concatenate([q0, np.zeros(2 * n)])


def _unit_vector(source: str, key: str, raw: Any) -> np.ndarray:
    vec = np.asarray(raw, dtype=float)
    norm = float(np.linalg.norm(vec))
    if norm == 0.0:
        raise InputError(source, key, "expected a non-zero axis vector")
    return vec / norm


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
    drift = values["alpha"] * rise / (1.0 + values["alpha"] * (values["T_amb"] - 293.15))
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
    drift = values["alpha"] * rise / (1.0 + values["alpha"] * (values["T_amb"] - 293.15))
    return rise, drift


class _Builder:
    """Turns a validated scene into an :class:`Assembly`, part type by part type."""

    def __init__(self, scene: Scene, stop_time: float | None) -> None:
        self.scene = scene
        self.src = scene.source
        self.stop_time = float(stop_time if stop_time is not None else scene.scene["stop_time"])
        self.psets: dict[str, params.ParameterSet] = {}
        for name, part in scene.parts.items():
            if part["type"] in params.SCHEMAS:
                self.psets[name] = params.load(
                    part["parameters"],
                    part["type"],
                    self.src,
                    f"parts.{name}.parameters",
                    overrides=part["params"],
                )
        self.units: list[Unit] = []
        self.fmus: dict[str, build.BuiltFMU] = {}
        self.blocks: dict[str, Any] = {}
        self.fixed: dict[tuple[str, str], np.ndarray] = {}
        self.initial: dict[str, dict[str, list[float]]] = {}
        self.pose: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # element -> initial (position, axis)
        self.fixed_pose: set[str] = set()  # coils that do not move
        self.omitted: list[str] = []
        self.bounds: dict[str, dict[str, Any]] = {}
        self.monitors: list[LimitMonitor] = []
        m = scene.master or {}
        self.rtol = float(m.get("rtol", 1e-6))
        self.integrator = str(m.get("integrator", "cvode"))

    def of_type(self, kind: str) -> list[tuple[str, dict[str, Any]]]:
        return [(n, p) for n, p in self.scene.parts.items() if p["type"] == kind]

    def fmu_unit(self, name: str, block: Any, fmu_block: Any, x0: np.ndarray | None = None) -> None:
        self.fmus[name] = build.build(fmu_block)
        if x0 is not None:
            block = dataclasses.replace(block, x0=tuple(float(v) for v in x0))
        self.blocks[name] = block
        scene_params = dict(zip(block.names("params"), block.p0, strict=True))
        self.units.append(
            FmuModelExchangeUnit(
                name,
                self.fmus[name].path,
                parameters=scene_params,
                initial_states=None if x0 is None else np.asarray(x0),
                rtol=self.rtol,
                integrator=self.integrator,
            )
        )

    def fingers(self) -> None:
        for name, part in self.of_type("finger"):
            pset = self.psets[name]
            n = int(round(pset.values["segments"]))
            mounted = [
                c for c, cp in self.scene.parts.items() if cp["type"] == "coil" and cp["mount"] == name
            ]
            tip_mass = sum(self.psets[c].values["mass"] for c in mounted)
            block = finger_model.block(_finger_values(self.scene, name, pset, tip_mass), n)
            if part["initial"] == "equilibrium":
                x0 = finger_equilibrium(block, n, part["pressure"])
            else:
                x0 = np.zeros(4 * n)
            _, y0 = block.function(x0, ca.DM([part["pressure"], 0, 0, 0, 0, 0, 0]), ca.DM(block.p0))
            y0 = np.asarray(y0).reshape(-1)
            tip, tip_axis = y0[0:3], y0[3:6]
            for c in mounted:
                self.pose[c] = (tip, tip_axis)
            self.initial[name] = {"tip_position": tip.tolist(), "tip_axis": tip_axis.tolist()}
            self.fmu_unit(name, block, finger_fmu_block(pset), x0)
            self.fixed[(name, "pressure")] = np.array([part["pressure"]])

    def _thermal(self, name: str, part: dict[str, Any]) -> bool:
        """Keep the coil's thermal state?  Decided from the drift bound (DESIGN §4)."""
        request = part["thermal"]
        key = f"parts.{name}.thermal"
        if request not in (True, False, "auto"):
            raise InputError(self.src, key, f'expected true, false or "auto", got {request!r}')
        values = self.psets[name].values
        if part["drive"] == "current":
            rise, drift = current_drive_bound(values, part["current"], part["voltage_max"], self.stop_time)
        else:
            rise, drift = thermal_drift_bound(values, abs(part["voltage"]), self.stop_time)
        tol = float(part["drift_tolerance"])
        record: dict[str, Any] = {
            "temperature_rise_bound_K": rise,
            "resistance_drift_bound": drift,
            "drift_tolerance": tol,
            "duration_s": self.stop_time,
        }
        if request is True:
            record["decision"] = "kept (thermal = true)"
            keep = True
        elif drift <= tol:
            record["decision"] = "omitted: resistance drift bound below drift_tolerance"
            keep = False
        elif request is False:
            raise InputError(
                self.src,
                key,
                f"cannot omit the thermal state: over {self.stop_time:g} s the resistance may drift by up to "
                f"{drift:.3g} (temperature rise up to {rise:.3g} K), above drift_tolerance {tol:g}",
            )
        else:
            record["decision"] = f"kept: resistance drift bound {drift:.3g} above drift_tolerance {tol:g}"
            keep = True
        self.bounds[f"{name}.thermal_state"] = record
        if not keep:
            self.omitted.append(f"{name}.thermal_state")
        return keep

    def coils(self) -> None:
        for name, part in self.of_type("coil"):
            if part["mount"]:
                if self.scene.parts[part["mount"]]["type"] != "finger":
                    raise InputError(self.src, f"parts.{name}.mount", "expected the name of a finger part")
            elif part["position"] is not None:
                axis = _unit_vector(
                    self.src, f"parts.{name}.axis", part["axis"] if part["axis"] is not None else [0, 0, 0]
                )
                self.pose[name] = (np.asarray(part["position"], dtype=float), axis)
                self.fixed_pose.add(name)
                self.initial[name] = {"position": list(part["position"]), "axis": axis.tolist()}
            thermal = self._thermal(name, part)
            block = coil_scene_block(self.psets[name], part, thermal)
            self.fmu_unit(name, block, coil_fmu_block(self.psets[name], thermal, part["drive"]))
            port = "current_setpoint" if part["drive"] == "current" else "voltage"  # the cut zeroes it
            self.fixed[(name, port)] = np.array([part[port.removesuffix("_setpoint")]])
            self.monitors.append(LimitMonitor(name, "temperature_margin", part["limit_policy"], port))

    def plates(self) -> None:
        for name, part in self.of_type("plate"):
            coil, magnet = part["below"], part["magnet"]
            if self.scene.parts[coil]["type"] != "coil" or coil not in self.fixed_pose:
                raise InputError(
                    self.src, f"parts.{name}.below", "expected a coil part with a fixed position"
                )
            if self.scene.parts[magnet]["type"] != "permanent_magnet":
                raise InputError(self.src, f"parts.{name}.magnet", "expected a permanent_magnet part")
            coil_pos, _ = self.pose[coil]
            mv = self.psets[magnet].values
            pv = self.psets[name].values
            magnet_top = coil_pos[2] - self.psets[coil].values["contact_radius"] - part["gap"]
            table_z = magnet_top - mv["height"] - pv["thickness"]
            values = dict(pv)
            values.update(
                magnet_height=mv["height"],
                x=float(coil_pos[0]),
                y=float(coil_pos[1]),
                table_z=table_z,
                gravity_z=float(self.scene.scene["gravity"][2]),
            )
            block = plate_model.block(values)
            neutral = dict(_file_values(self.psets[name]))
            neutral.update(magnet_height=mv["height"], x=0.0, y=0.0, table_z=0.0, gravity_z=-STANDARD_GRAVITY)
            self.fmu_unit(name, block, plate_model.block(neutral), np.asarray(block.x0))
            centre = np.array([coil_pos[0], coil_pos[1], block.x0[0] + pv["thickness"] + 0.5 * mv["height"]])
            self.initial[name] = {"table_z": [table_z], "magnet_position": centre.tolist()}
            self.pose[magnet] = (centre, np.zeros(3))

    def magnets(self) -> None:
        for name, part in self.of_type("permanent_magnet"):
            pv = self.psets[name].values
            key = f"parts.{name}"
            axis: np.ndarray | None = None
            if part["mount"]:
                if name not in self.pose:
                    raise InputError(
                        self.src, f"{key}.mount", "expected a plate part that carries this magnet"
                    )
                pos = self.pose[name][0]
            elif part["position"] is not None:
                pos = np.asarray(part["position"], dtype=float)
            elif part["offset_from"] and part["offset"] is not None:
                ref = part["offset_from"]
                if ref not in self.pose:
                    raise InputError(
                        self.src,
                        f"{key}.offset_from",
                        f"'{ref}' has no initial pose (a coil on a finger, or a placed element)",
                    )
                pos = self.pose[ref][0] + np.asarray(part["offset"], dtype=float)
                axis = self.pose[ref][1]
            else:
                raise InputError(
                    self.src, key, "expected 'position', 'mount', or 'offset_from' with 'offset'"
                )
            if part["axis"] is not None:
                axis = np.asarray(part["axis"], dtype=float)
            axis = _unit_vector(self.src, f"{key}.axis", axis if axis is not None else [0, 0, 0])
            moment = permanent_magnet_moment(pv["remanence"], cylinder_volume(pv["diameter"], pv["height"]))
            self.pose[name] = (pos, axis)
            self.initial[name] = {"position": pos.tolist(), "axis": axis.tolist(), "moment": [moment]}
            ports = ports_from(
                [("position", 3, "m"), ("axis", 3, "1"), ("velocity", 3, "m/s"), ("moment", 1, "A.m2")]
            )
            self.units.append(ConstantUnit(name, ports, np.concatenate([pos, axis, np.zeros(3), [moment]])))

    def magnetics(self) -> None:
        for name, part in self.of_type("magnetics"):
            elements = [
                Element(
                    e,
                    self.psets[e].values["contact_radius"],
                    self.psets[e].values["turns"] if self.scene.parts[e]["type"] == "coil" else 0.0,
                )
                for e in part["elements"]
            ]
            law = Law(part["law"], part["gap_area"], part["min_gap"])
            try:
                if part["law"] == "finite":  # exact finite-size magnets (magpylib), evaluated at macro steps
                    from . import finite_block

                    geometry = finite_block.geometry_from_parameter_sets(self.psets, part["elements"])
                    unit: Unit = finite_block.finite_unit(
                        name, elements, part["contact_stiffness"], part["contact_damping"], geometry
                    )
                else:
                    unit = magnetics_unit(
                        name, elements, part["contact_stiffness"], part["contact_damping"], law
                    )
                self.units.append(unit)
            except CosimError as exc:
                raise InputError(self.src, f"parts.{name}.law", str(exc)) from None
            for e in part["elements"]:
                if e in self.fixed_pose:  # a fixed coil gives its pose to the block directly
                    pos, axis = self.pose[e]
                    self.fixed[(name, f"{e}_position")] = pos
                    self.fixed[(name, f"{e}_axis")] = axis
                    self.fixed[(name, f"{e}_velocity")] = np.zeros(3)

    def connections(self) -> list[Connection]:
        by_name = {u.name: u for u in self.units}
        out = []
        for k, (su, sp, du, dp) in enumerate(self.scene.connections):
            key = f"connections[{k}]"
            src_unit, dst_unit = by_name[su], by_name[du]
            if sp not in src_unit.outputs_:
                raise InputError(
                    self.src,
                    f"{key}.from",
                    f"'{su}' has no output '{sp}' (outputs: {', '.join(src_unit.outputs_)})",
                )
            if dp not in dst_unit.inputs:
                raise InputError(
                    self.src,
                    f"{key}.to",
                    f"'{du}' has no input '{dp}' (inputs: {', '.join(dst_unit.inputs) or 'none'})",
                )
            a, b = src_unit.outputs_[sp], dst_unit.inputs[dp]
            if a.size != b.size:
                raise InputError(
                    self.src, key, f"size mismatch: {su}.{sp} has {a.size} values, {du}.{dp} expects {b.size}"
                )
            if not compatible(a.unit, b.unit):
                raise InputError(
                    self.src, key, f"unit mismatch: {su}.{sp} is [{a.unit}], {du}.{dp} expects [{b.unit}]"
                )
            if (du, dp) in self.fixed:
                raise InputError(
                    self.src, f"{key}.to", f"{du}.{dp} is already set by the scene (fixed pose or setting)"
                )
            out.append(Connection(su, sp, du, dp))
        connected = {(c.dst_unit, c.dst_port) for c in out}
        for unit in self.units:
            for port in unit.inputs:
                if (unit.name, port) not in connected and (unit.name, port) not in self.fixed:
                    raise InputError(self.src, "connections", f"input {unit.name}.{port} is not connected")
        return out


def assemble(scene: Scene, stop_time: float | None = None) -> Assembly:
    """Build the units and connections of ``scene`` (only the parts it lists).

    ``stop_time`` [s] overrides the scene's; it matters here because the
    thermal-state omission bound depends on the run's duration.
    """
    if scene.master is None:
        raise CosimError(f"{scene.source}: scene '{scene.name}' is an analysis, not a co-simulation")
    b = _Builder(scene, stop_time)
    b.fingers()
    b.coils()
    b.plates()
    b.magnets()
    b.magnetics()
    connections = b.connections()
    m = scene.master
    settings = apply_scene_settings(
        MasterSettings(
            algorithm=m["algorithm"], step=float(m["step"]), stop_time=b.stop_time, order=tuple(m["order"])
        ),
        m,
    )
    return Assembly(
        scene,
        b.units,
        connections,
        b.fixed,
        settings,
        b.fmus,
        b.psets,
        b.initial,
        b.omitted,
        b.bounds,
        b.monitors,
        b.blocks,
    )


def versions() -> dict[str, str]:
    import fmpy
    import h5netcdf
    import xarray

    from . import __version__

    return {
        "cosim": __version__,
        "python": platform.python_version(),
        "casadi": CASADI_VERSION,
        "fmpy": fmpy.__version__,
        "numpy": np.__version__,
        "xarray": xarray.__version__,
        "h5netcdf": h5netcdf.__version__,
    }


def simulate(assembly: Assembly, settings: MasterSettings | None = None) -> Result:
    """Run the master on an assembly; returns the master's :class:`~cosim.master.Result`."""
    try:
        return global_tolerance.run(
            assembly.units,
            assembly.connections,
            settings or assembly.settings,
            assembly.fixed_inputs,
            assembly.monitors,
        )
    finally:
        for unit in assembly.units:
            unit.close()
