"""Co-simulation FMUs (FMI 2.0 and 3.0) as units of the master, stepped with ``doStep``.

A co-simulation FMU brings its own solver: the master sets its inputs, calls
``doStep(t, h)`` and reads its outputs.  Rollback uses the FMU's own state
snapshots (``fmi2GetFMUstate`` / ``fmi3GetFMUState``); an FMU without
``canGetAndSetFMUstate`` can run only with the explicit fixed-step
algorithms, and the master says so when another algorithm needs rollback.

Inputs: FMI co-simulation FMUs see piecewise-constant inputs (this adapter
does not use ``canInterpolateInputs``), so an extrapolated input polynomial
is given as its mean over the step (the constant with the same integral);
with extrapolation the coupling error of such a unit is therefore of second
order at best (docs/numerics.md).  The step-map sensitivity needed by the
Newton coupling is computed by finite differences of repeated steps with
rollback (:meth:`cosim.units.protocol.Unit.step_sensitivity`).
"""

from __future__ import annotations

import shutil
import tempfile
import weakref
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.errors import CosimError, SimulationError
from cosim.units.protocol import Unit, UnitStats, direct_feedthrough, group_ports


class FmuCoSimulationUnit(Unit):
    """An FMI 2.0 or 3.0 co-simulation FMU (FMPy ``FMU2Slave`` / ``FMU3Slave``)."""

    def __init__(self, name: str, fmu_path: Path | str, parameters: dict[str, float] | None = None) -> None:
        super().__init__(name)
        self.fmu_path = Path(fmu_path)
        self.md = read_model_description(str(fmu_path))
        if self.md.coSimulation is None:
            raise CosimError(f"unit '{name}': {self.fmu_path.name} is not a co-simulation FMU")
        self.fmi_version = str(self.md.fmiVersion)
        if self.fmi_version not in ("2.0", "3.0"):
            raise CosimError(f"unit '{name}': FMI {self.fmi_version} is not supported (2.0 or 3.0)")
        self._tmp = tempfile.mkdtemp(prefix=f"cosim-cs-{name}-")
        self.unzipdir = extract(str(fmu_path), unzipdir=self._tmp)
        weakref.finalize(self, shutil.rmtree, self._tmp, True)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        real = ("Real", "Float64")
        units = {v.name: (v.unit or "1") for v in self.md.modelVariables}
        ins = [(v.name, units[v.name]) for v in self.md.modelVariables if v.causality == "input"]
        outs = [(v.name, units[v.name]) for v in self.md.modelVariables if v.causality == "output"]
        for v in self.md.modelVariables:
            if v.causality in ("input", "output") and v.type not in real:
                raise CosimError(
                    f"unit '{name}': variable '{v.name}' is {v.type}; only real ports are supported"
                )
        self.inputs = group_ports(ins)
        self.outputs_ = group_ports(outs)
        self.params = {
            v.name: float(v.start)
            for v in self.md.modelVariables
            if v.causality == "parameter" and v.type in real and v.start is not None
        }
        for key, value in (parameters or {}).items():
            if key not in self.params:
                raise KeyError(f"unit '{name}' has no parameter '{key}'")
            self.params[key] = float(value)
        self.can_rollback = bool(self.md.coSimulation.canGetAndSetFMUstate)
        self.feedthrough_inputs = direct_feedthrough(self.md, self.inputs)
        self.feedthrough = bool(self.feedthrough_inputs)
        self._in_vrs = [self.vr[n] for p in self.inputs.values() for n in p.names]
        self._out_vrs = [self.vr[n] for p in self.outputs_.values() for n in p.names]
        self._u = np.zeros(len(self._in_vrs))
        self._held: list[Any] = []
        self.fmu: FMU2Slave | FMU3Slave | None = None
        self.t = 0.0

    def initialize(self, t0: float) -> None:
        self.close()
        self.stats = UnitStats()
        cls = FMU2Slave if self.fmi_version == "2.0" else FMU3Slave
        fmu = cls(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        fmu.instantiate()
        names = list(self.params)
        values = [self.params[n] for n in names]
        vrs = [self.vr[n] for n in names]
        if isinstance(fmu, FMU2Slave):
            fmu.setupExperiment(startTime=t0)
            if vrs:
                fmu.setReal(vrs, values)
            fmu.enterInitializationMode()
        else:
            if vrs:
                fmu.setFloat64(vrs, values)
            fmu.enterInitializationMode(startTime=t0)
        fmu.exitInitializationMode()
        self.fmu = fmu
        self.t = t0

    def _write(self, u: np.ndarray) -> None:
        assert self.fmu is not None
        if not self._in_vrs:
            return
        if isinstance(self.fmu, FMU2Slave):
            self.fmu.setReal(self._in_vrs, u.tolist())
        else:
            self.fmu.setFloat64(self._in_vrs, u.tolist())

    def set_inputs(self, u: np.ndarray) -> None:
        self._u[:] = u
        self._write(self._u)

    def step(self, t: float, h: float) -> None:
        assert self.fmu is not None
        try:
            # the master may restore an earlier state (rollback) whenever the FMU can do that
            keep = not self.can_rollback
            if isinstance(self.fmu, FMU2Slave):
                self.fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=keep)
            else:
                _, terminate, early, last = self.fmu.doStep(t, h, noSetFMUStatePriorToCurrentPoint=keep)
                if terminate or early:
                    raise SimulationError(
                        self.name,
                        "<fmu>",
                        t,
                        f"doStep returned early at t = {last:.6g} s (terminate={terminate})",
                    )
        except SimulationError:
            raise
        except Exception as exc:  # FMPy raises FMICallException on an FMU error status
            raise SimulationError(self.name, "<fmu>", t, f"FMU error in doStep: {exc}") from None
        self.t = t + h
        self.stats.steps += 1

    def outputs(self) -> np.ndarray:
        assert self.fmu is not None
        if not self._out_vrs:
            return np.zeros(0)
        if isinstance(self.fmu, FMU2Slave):
            return np.array(self.fmu.getReal(self._out_vrs), dtype=float)
        return np.array(self.fmu.getFloat64(self._out_vrs), dtype=float)

    def save_state(self) -> Any:
        assert self.fmu is not None
        if not self.can_rollback:
            raise CosimError(
                f"unit '{self.name}' cannot roll back ({self.fmu_path.name} does not declare "
                "canGetAndSetFMUstate): use the explicit fixed-step jacobi or gauss-seidel algorithm"
            )
        handle = self.fmu.getFMUstate() if isinstance(self.fmu, FMU2Slave) else self.fmu.getFMUState()
        state = (self.t, self._u.copy(), handle)
        self._held.append(handle)
        return state

    def restore_state(self, state: Any) -> None:
        assert self.fmu is not None
        t, u, handle = state
        if isinstance(self.fmu, FMU2Slave):
            self.fmu.setFMUstate(handle)
        else:
            self.fmu.setFMUState(handle)
        self.t = t
        self.set_inputs(u)

    def discard_state(self, state: Any) -> None:
        if self.fmu is None:
            return
        handle = state[2]
        for k, held in enumerate(self._held):
            if held is handle:
                del self._held[k]
                self._free(handle)
                return

    def _free(self, handle: Any) -> None:
        assert self.fmu is not None
        if isinstance(self.fmu, FMU2Slave):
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


__all__ = ["FmuCoSimulationUnit"]
