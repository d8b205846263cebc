"""Model-exchange FMUs as co-simulation units, integrated by a stiff solver per macro step.

:class:`FmuModelExchangeUnit`: an FMI 3.0 model-exchange FMU loaded with
FMPy and integrated over each macro step by an implicit, stiff-capable
method: SUNDIALS CVODE BDF (the build shipped inside FMPy, the default) or
Radau IIA of order 5 (scipy).  The master owns the continuous states
(CasADi's FMUs do not implement ``fmi3GetFMUState``), so save/restore is
a copy of the state vector (and the inputs) and rollback is exact.  A
time-varying input polynomial is written into the FMU at every
right-hand-side evaluation.  Linearisations ``A, B, C, D`` come from the
FMU's directional derivatives (``fmi3GetDirectionalDerivative``).

This is the fast path for the project's own CasADi FMUs: FMUs with event indicators, step
events, no continuous states, FMI 2.0 or non-Float64 ports are refused at load (they would run
and be wrong) and run as :class:`cosim.units.fmu_me_events.FmuEventUnit` instead.  The FMU is
unpacked once into the content-addressed cache of :mod:`cosim.units.unpack`.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import read_model_description
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver
from scipy.integrate import solve_ivp

from cosim.core.algorithms import InputPolynomial, step_map_sensitivity
from cosim.errors import CosimError, SimulationError
from cosim.units.fast_cvode import _FastCVode
from cosim.units.protocol import Unit, UnitStats, direct_feedthrough, group_ports
from cosim.units.unpack import unpacked

INTEGRATORS = ("cvode", "radau")
"""Integrators for model-exchange FMUs (the README gives the measurement behind the default, CVODE)."""

DEFAULT_RTOL = 1e-6
"""Relative tolerance [1] of a model-exchange FMU's integrator unless the scene's ``master.rtol`` says otherwise."""


def _check_fast_path(md: Any, fmu: str) -> None:
    """Refuse at load what the fast path does not handle (it would run and be wrong): events,
    FMI 2.0, no continuous states, ports that are not Float64.  Such FMUs run as
    :class:`cosim.units.fmu_me_events.FmuEventUnit` (the ``fmu`` part type chooses it)."""
    why = ""
    if str(md.fmiVersion) != "3.0":
        why = f"FMI {md.fmiVersion} (the fast path is FMI 3.0)"
    elif md.modelExchange is None:
        why = "no model-exchange interface"
    elif md.numberOfEventIndicators:
        why = f"{md.numberOfEventIndicators} event indicators (state events)"
    elif not md.derivatives:
        why = "no continuous states"
    elif getattr(md.modelExchange, "needsCompletedIntegratorStep", False):
        why = "completedIntegratorStep (step events)"
    else:
        odd = [
            v.name for v in md.modelVariables if v.causality in ("input", "output") and v.type != "Float64"
        ]
        if odd:
            why = f"the non-Float64 port '{odd[0]}'"
    if why:
        raise CosimError(
            f"FMU {fmu}: {why} is not supported by FmuModelExchangeUnit; use "
            'cosim.units.fmu_me_events.FmuEventUnit (a scene\'s type = "fmu" part)'
        )


class FmuModelExchangeUnit(Unit):
    """An FMI 3.0 model-exchange FMU (FMPy) integrated by CVODE over each macro step."""

    def __init__(
        self,
        name: str,
        fmu_path: Path,
        parameters: dict[str, float] | None = None,
        initial_states: np.ndarray | None = None,
        rtol: float = DEFAULT_RTOL,
        max_steps: int = 20000,
        integrator: str = "cvode",
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator '{integrator}' (expected {', '.join(INTEGRATORS)})")
        self.integrator = integrator
        super().__init__(name)
        self.fmu_path = Path(fmu_path)
        self.md = read_model_description(str(fmu_path))
        _check_fast_path(self.md, self.fmu_path.name)
        self.unzipdir = str(unpacked(self.fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        units = {v.name: (v.unit or "1") for v in self.md.modelVariables}
        ins = [(v.name, units[v.name]) for v in self.md.modelVariables if v.causality == "input"]
        outs = [(v.name, units[v.name]) for v in self.md.modelVariables if v.causality == "output"]
        self.inputs = group_ports(ins)
        self.outputs_ = group_ports(outs)
        self.params = {v.name: float(v.start) for v in self.md.modelVariables if v.causality == "parameter"}
        self.state_names = [d.variable.derivative.name for d in self.md.derivatives]
        self.nx = len(self.state_names)
        for key, value in (parameters or {}).items():
            if key not in self.params:
                raise KeyError(f"unit '{name}' has no parameter '{key}'")
            self.params[key] = float(value)
        self._in_vrs = [self.vr[n] for p in self.inputs.values() for n in p.names]
        self._out_vrs = [self.vr[n] for p in self.outputs_.values() for n in p.names]
        self._state_vrs = [d.variable.derivative.valueReference for d in self.md.derivatives]
        self._der_vrs = [d.variable.valueReference for d in self.md.derivatives]
        # direct feedthrough from the ModelStructure (no dependency list: depends on everything)
        self.feedthrough_inputs = direct_feedthrough(self.md, self.inputs)
        self.feedthrough = bool(self.feedthrough_inputs)
        self._in_c = (ctypes.c_uint32 * len(self._in_vrs))(*self._in_vrs)
        self._out_c = (ctypes.c_uint32 * len(self._out_vrs))(*self._out_vrs)
        self._in_buf = (ctypes.c_double * max(len(self._in_vrs), 1))()
        self._out_buf = (ctypes.c_double * max(len(self._out_vrs), 1))()
        self._x = np.zeros(self.nx)
        self._u = np.zeros(len(self._in_vrs))
        self._x_c = (ctypes.c_double * max(self.nx, 1))()
        self._dx_c = (ctypes.c_double * max(self.nx, 1))()
        self.x0 = None if initial_states is None else np.asarray(initial_states, dtype=float)
        self.rtol = rtol
        self.max_steps = max_steps
        self.cvode_history = False  # keep CVODE's history across macro steps (cosim.units.fast_cvode)
        self.t = 0.0
        self.fmu: FMU3Model | None = None
        self.solver: CVodeSolver | None = None
        self._poly: InputPolynomial | None = None
        self._counter = ctypes.c_long()
        self._counter_ref = ctypes.byref(self._counter)

    def initialize(self, t0: float) -> None:
        self.close()
        self.stats = UnitStats()
        fmu = FMU3Model(
            guid=self.md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.md.modelExchange.modelIdentifier,
            instanceName=self.name,
        )
        fmu.instantiate()
        names = list(self.params)
        fmu.setFloat64([self.vr[n] for n in names], [self.params[n] for n in names])
        fmu.enterInitializationMode(startTime=t0)
        fmu.exitInitializationMode()
        fmu.enterContinuousTimeMode()
        fmu.setTime(t0)
        self.fmu = fmu
        self.t = t0
        self._poly = None
        if self.x0 is not None:
            if self.x0.shape != (self.nx,):
                raise ValueError(
                    f"unit '{self.name}': {self.nx} initial states expected, got {self.x0.shape}"
                )
            self._set_states(self.x0)
        fmu.getContinuousStates(self._x_c, self.nx)
        self._x[:] = np.array(self._x_c[: self.nx])

        class _NoInput:
            def apply(self, t: float) -> None:
                pass

        self.solver = _FastCVode(
            self,
            nx=self.nx,
            nz=0,
            get_x=fmu.getContinuousStates,
            set_x=fmu.setContinuousStates,
            get_dx=fmu.getContinuousStateDerivatives,
            get_z=lambda z, nz: None,
            get_nominals=fmu.getNominalsOfContinuousStates,
            set_time=fmu.setTime,  # held inputs; _set_time when they follow a polynomial
            input=_NoInput(),
            startTime=t0,
            relativeTolerance=self.rtol,
            maxNumSteps=self.max_steps,
        )
        self.solver.keep_history = self.cvode_history

    def _set_time(self, t: float) -> None:
        """CVODE's time callback: the FMU's time and, for a time-varying input, its value at ``t``."""
        assert self.fmu is not None
        self.fmu.setTime(t)
        if self._poly is not None:
            self.write_inputs(self._poly(t))

    def _set_states(self, x: np.ndarray) -> None:
        assert self.fmu is not None
        self._x_c[: self.nx] = x.tolist()
        self.fmu.setContinuousStates(self._x_c, self.nx)

    @property
    def input_polynomial(self) -> InputPolynomial | None:
        """The input signal over the current step, or None while the inputs are held."""
        return self._poly

    def write_inputs(self, u: np.ndarray) -> None:
        """Write the input vector ``u`` into the FMU now (without holding it for the step)."""
        assert self.fmu is not None
        n = len(self._in_vrs)
        if not n:
            return
        self._in_buf[:n] = u.tolist()
        self.fmu.fmi3SetFloat64(self.fmu.component, self._in_c, n, self._in_buf, n)

    def set_inputs(self, u: np.ndarray) -> None:
        self._hold()
        self._u[:] = u
        self.write_inputs(self._u)

    def _hold(self) -> None:
        """Inputs held over the step: CVODE calls the FMU's own setTime (no Python in between)."""
        self._poly = None
        if self.solver is not None and self.fmu is not None:
            self.solver.set_time = self.fmu.setTime

    def set_input_polynomial(self, poly: InputPolynomial) -> None:
        if poly.degree == 0:
            self.set_inputs(poly.coeffs[0])
            return
        self._poly = poly
        if self.solver is not None:
            self.solver.set_time = self._set_time
        self._u[:] = poly(poly.t_start)
        self.write_inputs(self._u)

    def _rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        assert self.fmu is not None
        if self._poly is not None:
            self.fmu.setTime(t)
            self.write_inputs(self._poly(t))
        self._x_c[: self.nx] = x.tolist()
        self.fmu.setContinuousStates(self._x_c, self.nx)
        self.fmu.getContinuousStateDerivatives(self._dx_c, self.nx)
        return np.array(self._dx_c[: self.nx])

    def _step_radau(self, t: float, h: float) -> None:
        assert self.fmu is not None
        self.fmu.setTime(t)  # with held inputs the model is autonomous over the step
        try:
            sol = solve_ivp(self._rhs, (t, t + h), self._x, method="Radau", rtol=self.rtol, atol=self.rtol)
        except Exception as exc:  # FMPy raises FMICallException on an FMU error status
            raise SimulationError(self.name, "<fmu>", t, f"FMU error: {exc}") from None
        if sol.status < 0:
            raise SimulationError(self.name, "<states>", t, f"integrator failed: {sol.message}")
        self._x[:] = sol.y[:, -1]
        self.stats.rhs_evaluations += int(sol.nfev)
        self.stats.integrator_steps += len(sol.t) - 1
        self.stats.steps += 1

    def _end_of_step(self, t_end: float) -> None:
        """After a step: hold the input at its end value (outputs at ``t_end`` see it)."""
        if self._poly is not None:
            self._u[:] = self._poly.end()
            self._hold()
            self.write_inputs(self._u)

    def step(self, t: float, h: float) -> None:
        assert self.fmu is not None
        if self.integrator == "radau":
            self._step_radau(t, h)
            self._end_of_step(t + h)
            self._set_states(self._x)
            self.t = t + h
            self.fmu.setTime(self.t)
            self._check_states(t + h)
            return
        solver = self.solver
        assert isinstance(solver, _FastCVode)
        solver.status = 0
        solver.reset(t)  # the FMU holds the states self._x (every path that changes them sets them)
        try:
            solver.step(t, t + h)
        except RuntimeError as exc:
            if solver.status > 1:
                raise SimulationError(
                    self.name, "<fmu>", t, f"FMU error status {solver.status} in a right-hand side"
                ) from None
            raise SimulationError(self.name, "<states>", t, f"integrator failed: {exc}") from None
        self._x[:] = np.ctypeslib.as_array(solver.px, (self.nx,))
        self._end_of_step(t + h)
        self.t = t + h
        solver.set_fmu_time(self.t)
        self._count()
        self._check_states(t + h)

    def _check_states(self, t: float) -> None:
        bad = ~np.isfinite(self._x)
        if bad.any():
            k = int(np.argmax(bad))
            raise SimulationError(self.name, self.state_names[k], t, f"state is {self._x[k]} (diverged)")

    def _count(self) -> None:
        assert isinstance(self.solver, _FastCVode)
        rhs, lin, steps = self.solver.counts()  # since the last step (the history may skip restarts)
        self.stats.rhs_evaluations += rhs + lin  # difference-quotient Jacobian columns are rhs too
        self.stats.integrator_steps += steps
        self.stats.steps += 1

    def outputs(self) -> np.ndarray:
        assert self.fmu is not None
        n = len(self._out_vrs)
        self.fmu.fmi3GetFloat64(self.fmu.component, self._out_c, n, self._out_buf, n)
        return np.array(self._out_buf[:n])

    def derivatives(self) -> np.ndarray:
        """State derivatives at the current states, time and inputs."""
        assert self.fmu is not None
        buf = (ctypes.c_double * max(self.nx, 1))()
        self._set_states(self._x)
        self.fmu.getContinuousStateDerivatives(buf, self.nx)
        return np.array(buf[: self.nx])

    def linearize(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``A = ∂f/∂x, B = ∂f/∂u, C = ∂y/∂x, D = ∂y/∂u`` at the current states, inputs and time.

        One ``fmi3GetDirectionalDerivative`` call per state and per input (seed 1)."""
        assert self.fmu is not None
        self._set_states(self._x)
        unknowns = self._der_vrs + self._out_vrs
        cols = []
        for vr in self._state_vrs + self._in_vrs:
            cols.append(self.fmu.getDirectionalDerivative(unknowns, [vr], [1.0]))
        self.stats.directional_derivatives += len(cols)
        J = np.array(cols, dtype=float).T.reshape(len(unknowns), len(cols))
        nx = self.nx
        return J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]

    def step_sensitivity(self, t: float, h: float, poly: InputPolynomial) -> np.ndarray:
        """``∂y(t+h)/∂u_end`` of the unit linearised at its current state (exact for linear units)."""
        self.fmu_time(t)
        A, B, C, D = self.linearize()
        return step_map_sensitivity(A, B, C, D, h, poly.end_basis)

    def fmu_time(self, t: float) -> None:
        assert self.fmu is not None
        self.fmu.setTime(t)

    @property
    def states(self) -> np.ndarray:
        return self._x.copy()

    def set_states(self, x: np.ndarray) -> None:
        self._x[:] = x
        self._set_states(self._x)

    def save_state(self) -> Any:
        return (self.t, self._x.copy(), self._u.copy())

    def restore_state(self, state: Any) -> None:
        self.t, x, u = state
        self._x[:] = x
        self._set_states(self._x)
        self.set_inputs(u)
        self.fmu_time(self.t)

    def close(self) -> None:
        if self.fmu is not None:
            try:
                self.fmu.terminate()
                self.fmu.freeInstance()
            finally:
                self.fmu = None
                self.solver = None


__all__ = ["DEFAULT_RTOL", "INTEGRATORS", "FmuModelExchangeUnit"]
