"""Scene -> units and connections: the assembly of a co-simulation.

:func:`assemble` turns a validated scene into an :class:`Assembly`: only the parts the scene
lists are built, each by its part type's ``build`` hook (:mod:`cosim.parts`), part type by part
type in build order; then the scene's connections are checked (ports exist, sizes and units
agree, every input is connected or fixed).  :func:`simulate` runs the master on it.
"""

from __future__ import annotations

import dataclasses
import platform
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.assembly import build
from cosim.assembly.build import CASADI_VERSION
from cosim.config import params
from cosim.config.scene import Scene
from cosim.core.quantities import compatible
from cosim.errors import CosimError, InputError
from cosim.master import (
    Connection,
    LimitMonitor,
    MasterSettings,
    Result,
    apply_scene_settings,
    global_tolerance,
)
from cosim.parts import REGISTRY, build_order
from cosim.units import DEFAULT_RTOL, INTEGRATORS, FmuModelExchangeUnit, Unit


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


class Builder:
    """Turns a validated scene into an :class:`Assembly`, part type by part type.

    It is the :class:`~cosim.parts.base.BuildContext` the part types' ``build`` hooks extend."""

    def __init__(self, scene: Scene, stop_time: float | None) -> None:
        self.scene = scene
        self.src = scene.source
        self.stop_time = float(stop_time if stop_time is not None else scene.scene["stop_time"])
        self.psets: dict[str, params.ParameterSet] = {}
        for name, part in scene.parts.items():
            if REGISTRY[part["type"]].parameters is not None:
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
        self.rtol = float(m.get("rtol", DEFAULT_RTOL))
        self.integrator = str(m.get("integrator", INTEGRATORS[0]))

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

    def build_parts(self) -> None:
        """Every part's units, part type by part type in build order (:func:`cosim.parts.build_order`)."""
        for part_type in build_order():
            for name, part in self.of_type(part_type.name):
                part_type.build(self, name, part)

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
    b = Builder(scene, stop_time)
    b.build_parts()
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

    from cosim import __version__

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
    """Run the master on an assembly; returns the master's :class:`~cosim.master.master.Result`."""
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
