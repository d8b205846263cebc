"""What the model-exchange and co-simulation adapters of foreign FMUs share.

:class:`FmuUnitBase` reads the modelDescription, refuses what the adapters do not handle
(:func:`cosim.units.fmi_vars.check_features`), unpacks the FMU once into the content-addressed
cache (:func:`cosim.units.unpack.unpacked`), makes every input and output variable a real port
(``rename`` maps a variable name to a port name; ``a_x, a_y, a_z`` group into a vector port as
for the project's own FMUs; ``units`` gives a unit to a port variable the FMU declares none
for, never overriding a declared one), checks the start values it is given, and reads and writes the
ports through :class:`~cosim.units.fmi_vars.PortIO`.  Rollback uses the FMU's own state
snapshots (``fmi2GetFMUstate`` / ``fmi3GetFMUState``) when the FMU declares
``canGetAndSetFMUstate``; otherwise :attr:`can_rollback` is false and the master refuses the
algorithms that roll back (:class:`cosim.master.master.Master`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description

from cosim.errors import CosimError
from cosim.units.fmi_vars import PortIO, check_features, port_variables, unit_of
from cosim.units.protocol import Unit, UnitStats, group_ports
from cosim.units.unpack import unpacked

INTERFACES = ("co-simulation", "model-exchange")


def start_value(v: Any) -> float | None:
    """The start value of ``v`` from the modelDescription as a float (booleans 1/0), or None."""
    s = v.start
    if s is None:
        return None
    if isinstance(s, str):
        low = s.strip().lower()
        if low in ("true", "false"):
            return 1.0 if low == "true" else 0.0
        try:
            return float(s)
        except ValueError:
            return None
    return float(s)


def settable(v: Any) -> bool:
    """Can ``v`` get a start value before initialisation (FMI 2.0/3.0 rules, simplified)?"""
    if v.variability == "constant":
        return False
    return v.causality in ("parameter", "input") or (v.initial in ("exact", "approx"))


class FmuUnitBase(Unit):
    """Ports, start values, unpacking and FMU-state rollback of an FMI 2.0/3.0 FMU (module docstring)."""

    interface: str = ""

    def __init__(
        self,
        name: str,
        fmu_path: Path | str,
        parameters: dict[str, float] | None = None,
        ignore: tuple[str, ...] = (),
        rename: dict[str, str] | None = None,
        units: dict[str, str] | None = None,
    ) -> None:
        super().__init__(name)
        self.fmu_path = Path(fmu_path)
        self.label = f"FMU {self.fmu_path.name}"
        try:
            self.md = read_model_description(str(fmu_path))
        except Exception as exc:  # FMPy raises plain exceptions on unreadable archives
            raise CosimError(f"{self.label}: cannot read modelDescription.xml ({exc})") from None
        check_features(self.md, self.label, self.interface, ignore)
        self.fmi_version = str(self.md.fmiVersion)
        self.impl = self.md.modelExchange if self.interface == "model-exchange" else self.md.coSimulation
        self.unzipdir = str(unpacked(self.fmu_path))
        self.variables = {v.name: v for v in self.md.modelVariables}
        rename = dict(rename or {})
        ins = port_variables(self.md, "input", ignore)
        outs = port_variables(self.md, "output", ignore)
        for old in rename:
            if old not in {v.name for v in ins + outs}:
                raise CosimError(f"{self.label}: cannot rename '{old}' (not an input or output)")
        self._port_var: dict[str, Any] = {rename.get(v.name, v.name): v for v in ins + outs}
        declared = self._declared_units(units or {}, ins + outs)
        self.inputs = group_ports([(rename.get(v.name, v.name), declared[v.name]) for v in ins])
        self.outputs_ = group_ports([(rename.get(v.name, v.name), declared[v.name]) for v in outs])
        self._in_vars = [self._port_var[n] for p in self.inputs.values() for n in p.names]
        self._out_vars = [self._port_var[n] for p in self.outputs_.values() for n in p.names]
        self.discrete_inputs = np.array([v.variability == "discrete" for v in self._in_vars], dtype=bool)
        self.start: dict[str, float] = {}
        for key, value in (parameters or {}).items():
            v = self.variables.get(key)
            if v is None or not settable(v) or v.name in set(ignore):
                raise CosimError(f"{self.label}: '{key}' is not a variable with a settable start value")
            self.start[key] = float(value)
        self.can_rollback = bool(getattr(self.impl, "canGetAndSetFMUstate", False))
        self.feedthrough_inputs = self._feedthrough()
        self.feedthrough = bool(self.feedthrough_inputs)
        self._u = np.array([start_value(v) or 0.0 for v in self._in_vars])
        self._held: list[Any] = []
        self.fmu: Any = None
        self._in_io: PortIO | None = None
        self._out_io: PortIO | None = None
        self.t = 0.0
        self._configure()

    def _configure(self) -> None:
        """What an adapter sets up after the shared constructor (interface capabilities)."""

    def _start(self, cls: Any, t0: float) -> Any:
        """Instantiate the FMU with FMPy's class ``cls`` and initialise it at ``t0``.

        Releases a previous instance, resets the statistics, sets the start values and the current
        inputs in initialisation mode and leaves the FMU after ``exitInitializationMode``."""
        self.close()
        self.stats = UnitStats()
        fmu = cls(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.impl.modelIdentifier,
            instanceName=self.name,
        )
        fmu.instantiate()
        self.t = t0
        self._bind(fmu)
        if self.fmi_version == "2.0":
            fmu.setupExperiment(startTime=t0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=t0)
        self._write_inputs()
        fmu.exitInitializationMode()
        return fmu

    def _declared_units(self, units: dict[str, str], ports: list[Any]) -> dict[str, str]:
        """Each port variable's unit: the FMU's, or for a variable without one the scene's ``units``."""
        out = {v.name: unit_of(v) for v in ports}
        for var, unit in units.items():
            v = self.variables.get(var)
            if v is None or var not in out:
                raise CosimError(f"{self.label}: cannot give a unit to '{var}' (not an input or output)")
            if unit_of(v) != "1" or v.unit:  # declared by the FMU (or its type): never overridden
                raise CosimError(
                    f"{self.label}: '{var}' has its own unit [{unit_of(v)}]; it cannot be changed"
                )
            out[var] = unit
        return out

    def _feedthrough(self) -> set[str]:
        """Port scalars that some output depends on directly (ModelStructure; none listed: all)."""
        by_var = {v.name: n for n, v in self._port_var.items()}
        ins = {v.name for v in self._in_vars}
        out: set[str] = set()
        for o in self.md.outputs:
            deps = ins if o.dependencies is None else {d.name for d in o.dependencies} & ins
            out |= {by_var[d] for d in deps}
        return out

    def _bind(self, fmu: Any) -> None:
        """Set the start values on the freshly instantiated ``fmu`` and prepare the port I/O."""
        self.fmu = fmu
        if self.start:
            names = list(self.start)
            io = PortIO(fmu, [self.variables[n] for n in names], self.fmi_version, self.name)
            io.write(np.array([self.start[n] for n in names]), self.t)
        self._in_io = PortIO(fmu, self._in_vars, self.fmi_version, self.name)
        self._out_io = PortIO(fmu, self._out_vars, self.fmi_version, self.name)

    def _write_inputs(self) -> None:
        assert self._in_io is not None
        if self._in_io.n:
            self._in_io.write(self._u, self.t)

    def outputs(self) -> np.ndarray:
        assert self._out_io is not None
        return self._out_io.read(self.t) if self._out_io.n else np.zeros(0)

    def outputs_into(self, out: np.ndarray) -> None:
        """The output vector written into ``out`` (the master's per-step fast path)."""
        assert self._out_io is not None
        if self._out_io.n:
            self._out_io.read_into(out, self.t)

    # ------------------------------------------------------------------ rollback

    def _snapshot(self) -> Any:
        if not self.can_rollback:
            raise CosimError(
                f"unit '{self.name}' cannot roll back ({self.fmu_path.name} does not declare "
                "canGetAndSetFMUstate): use the explicit fixed-step jacobi or gauss-seidel algorithm"
            )
        handle = self.fmu.getFMUstate() if self.fmi_version == "2.0" else self.fmu.getFMUState()
        self._held.append(handle)
        return handle

    def _reset_to(self, handle: Any) -> None:
        if self.fmi_version == "2.0":
            self.fmu.setFMUstate(handle)
        else:
            self.fmu.setFMUState(handle)

    def discard_state(self, state: Any) -> None:
        if self.fmu is None:
            return
        handle = state[-1]
        for k, held in enumerate(self._held):
            if held is handle:
                del self._held[k]
                self._free(handle)
                return

    def _free(self, handle: Any) -> None:
        if self.fmi_version == "2.0":
            self.fmu.freeFMUstate(handle)
        else:
            self.fmu.freeFMUState(handle)

    def close(self) -> None:
        if self.fmu is not None:
            try:
                for handle in self._held:
                    self._free(handle)
                self._held.clear()
                self.fmu.terminate()
                self.fmu.freeInstance()
            finally:
                self.fmu = None
                self._in_io = self._out_io = None


__all__ = ["INTERFACES", "FmuUnitBase", "settable", "start_value"]
