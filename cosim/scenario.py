"""Scene -> units and connections -> master -> dataset: the front door ``run``.

Only the parts a scene lists are built and instantiated.  Part types:

* ``finger``: the finger FMU (:mod:`cosim_models.finger`); the masses of the
  coils mounted on it load its tip node; it starts at its static equilibrium
  under pressure and gravity (coil off) unless ``initial = "straight"``;
* ``coil``: the coil FMU (:mod:`cosim_models.coil`), voltage-driven;
* ``permanent_magnet``: a fixed magnet (a constant unit), placed at
  ``position`` or at ``offset`` from another element's initial position;
* ``magnetics``: the native magnetic-interaction unit
  (:mod:`cosim.magnetic_block`).
"""

from __future__ import annotations

import dataclasses
import json
import platform
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import STANDARD_GRAVITY
from cosim_models import coil as coil_model
from cosim_models import finger as finger_model
from cosim_models.magnetics import cylinder_volume, permanent_magnet_moment

from . import build, params
from .adapters import ConstantUnit, FmuModelExchangeUnit, Unit, ports_from
from .build import CASADI_VERSION
from .errors import CosimError, InputError
from .magnetic_block import Element, magnetics_unit
from .master import Connection, LimitMonitor, Master, MasterSettings, Result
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


def coil_fmu_block(pset: params.ParameterSet, thermal: bool = True) -> Any:
    """The coil block an FMU is built from (the parameter file's values)."""
    return coil_model.block(_file_values(pset), thermal=thermal)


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


def assemble(scene: Scene) -> Assembly:
    src = scene.source
    psets: dict[str, params.ParameterSet] = {}
    for name, part in scene.parts.items():
        if part["type"] in params.SCHEMAS:
            psets[name] = params.load(
                part["parameters"], part["type"], src, f"parts.{name}.parameters", overrides=part["params"]
            )
    units: list[Unit] = []
    fmus: dict[str, build.BuiltFMU] = {}
    fixed: dict[tuple[str, str], np.ndarray] = {}
    initial: dict[str, dict[str, list[float]]] = {}
    element_pose: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    rtol = float(scene.master["rtol"])
    integrator = str(scene.master["integrator"])
    omitted: list[str] = []
    monitors: list[LimitMonitor] = []
    blocks: dict[str, Any] = {}

    # fingers first: their initial poses place the mounted coils
    for name, part in scene.parts.items():
        if part["type"] != "finger":
            continue
        pset = psets[name]
        n = int(round(pset.values["segments"]))
        tip_mass = sum(
            psets[c].values["mass"]
            for c, cp in scene.parts.items()
            if cp["type"] == "coil" and cp["mount"] == name
        )
        block = finger_model.block(_finger_values(scene, name, pset, tip_mass), n)
        fmu_block = finger_fmu_block(pset)
        x0 = (
            finger_equilibrium(block, n, part["pressure"])
            if part["initial"] == "equilibrium"
            else np.zeros(4 * n)
        )
        _, y0 = block.function(x0, ca.DM([part["pressure"], 0, 0, 0, 0, 0, 0]), ca.DM(block.p0))
        y0 = np.asarray(y0).reshape(-1)
        tip, tip_axis = y0[0:3], y0[3:6]
        for c, cp in scene.parts.items():
            if cp["type"] == "coil" and cp["mount"] == name:
                element_pose[c] = (tip, tip_axis)
        initial[name] = {"tip_position": tip.tolist(), "tip_axis": tip_axis.tolist()}
        fmus[name] = build.build(fmu_block)
        blocks[name] = dataclasses.replace(block, x0=tuple(float(v) for v in x0))
        scene_params = dict(zip(block.names("params"), block.p0, strict=True))
        units.append(
            FmuModelExchangeUnit(
                name,
                fmus[name].path,
                parameters=scene_params,
                initial_states=x0,
                rtol=rtol,
                integrator=integrator,
            )
        )
        fixed[(name, "pressure")] = np.array([part["pressure"]])

    for name, part in scene.parts.items():
        if part["type"] != "coil":
            continue
        if part["mount"] and scene.parts[part["mount"]]["type"] != "finger":
            raise InputError(src, f"parts.{name}.mount", "expected the name of a finger part")
        if not part["thermal"]:
            omitted.append(f"{name}.thermal_state")
        block = coil_model.block(psets[name].values, thermal=part["thermal"])
        fmus[name] = build.build(coil_fmu_block(psets[name], part["thermal"]))
        blocks[name] = block
        scene_params = dict(zip(block.names("params"), block.p0, strict=True))
        units.append(
            FmuModelExchangeUnit(
                name, fmus[name].path, parameters=scene_params, rtol=rtol, integrator=integrator
            )
        )
        fixed[(name, "voltage")] = np.array([part["voltage"]])
        monitors.append(LimitMonitor(name, "temperature_margin", part["limit_policy"], "voltage"))

    for name, part in scene.parts.items():
        if part["type"] != "permanent_magnet":
            continue
        pv = psets[name].values
        if part["position"] is not None:
            pos = np.asarray(part["position"], dtype=float)
            axis = None
        elif part["offset_from"] and part["offset"] is not None:
            ref = part["offset_from"]
            if ref not in element_pose:
                raise InputError(
                    src,
                    f"parts.{name}.offset_from",
                    f"'{ref}' has no initial pose (a coil mounted on a finger, or a placed magnet)",
                )
            pos = element_pose[ref][0] + np.asarray(part["offset"], dtype=float)
            axis = element_pose[ref][1]
        else:
            raise InputError(src, f"parts.{name}", "expected 'position', or 'offset_from' with 'offset'")
        if part["axis"] is not None:
            axis = np.asarray(part["axis"], dtype=float)
        if axis is None or float(np.linalg.norm(axis)) == 0:
            raise InputError(src, f"parts.{name}.axis", "expected a non-zero axis vector")
        axis = axis / np.linalg.norm(axis)
        moment = permanent_magnet_moment(pv["remanence"], cylinder_volume(pv["diameter"], pv["height"]))
        element_pose[name] = (pos, axis)
        initial[name] = {"position": pos.tolist(), "axis": axis.tolist(), "moment": [moment]}
        ports = ports_from(
            [("position", 3, "m"), ("axis", 3, "1"), ("velocity", 3, "m/s"), ("moment", 1, "A.m2")]
        )
        units.append(ConstantUnit(name, ports, np.concatenate([pos, axis, np.zeros(3), [moment]])))

    for name, part in scene.parts.items():
        if part["type"] != "magnetics":
            continue
        elements = [Element(e, psets[e].values["contact_radius"]) for e in part["elements"]]
        units.append(magnetics_unit(name, elements, part["contact_stiffness"], part["contact_damping"]))

    by_name = {u.name: u for u in units}
    connections = []
    for k, (su, sp, du, dp) in enumerate(scene.connections):
        key = f"connections[{k}]"
        src_unit, dst_unit = by_name[su], by_name[du]
        if sp not in src_unit.outputs_:
            raise InputError(
                src, f"{key}.from", f"'{su}' has no output '{sp}' (outputs: {', '.join(src_unit.outputs_)})"
            )
        if dp not in dst_unit.inputs:
            raise InputError(
                src,
                f"{key}.to",
                f"'{du}' has no input '{dp}' (inputs: {', '.join(dst_unit.inputs) or 'none'})",
            )
        a, b = src_unit.outputs_[sp], dst_unit.inputs[dp]
        if a.size != b.size:
            raise InputError(
                src, key, f"size mismatch: {su}.{sp} has {a.size} values, {du}.{dp} expects {b.size}"
            )
        if not compatible(a.unit, b.unit):
            raise InputError(
                src, key, f"unit mismatch: {su}.{sp} is [{a.unit}], {du}.{dp} expects [{b.unit}]"
            )
        connections.append(Connection(su, sp, du, dp))
    connected = {(c.dst_unit, c.dst_port) for c in connections}
    for unit in units:
        for port in unit.inputs:
            if (unit.name, port) not in connected and (unit.name, port) not in fixed:
                raise InputError(src, "connections", f"input {unit.name}.{port} is not connected")
    m = scene.master
    settings = MasterSettings(
        algorithm=m["algorithm"],
        step=float(m["step"]),
        stop_time=float(scene.scene["stop_time"]),
        order=tuple(m["order"]),
    )
    return Assembly(
        scene, units, connections, fixed, settings, fmus, psets, initial, omitted, monitors, blocks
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
    master = Master(
        assembly.units,
        assembly.connections,
        settings or assembly.settings,
        assembly.fixed_inputs,
        assembly.monitors,
    )
    try:
        return master.run()
    finally:
        master.close()


def dump_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True)
