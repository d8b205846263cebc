"""Unit adapters: everything the master steps speaks one small protocol.

A unit has named vector *ports* (inputs and outputs, each with a size and an
SI unit) and implements::

    initialize(t0)            set up at the start time
    set_inputs(u)             the whole input vector (ndarray, port order), held constant
    set_input_polynomial(p)   an input signal over the next step (InputPolynomial);
                              units that cannot follow one hold its mean over the step
    step(t, h)                advance from t to t + h
    outputs() -> ndarray      the whole output vector at the current time
    save_state() / restore_state(s)   exact snapshot, for rollback (bit for bit)
    discard_state(s)          a snapshot is no longer needed
    step_sensitivity(t, h, p) d outputs(t+h) / d (end value of the input polynomial p)
    stats                     counters (rhs evaluations, integrator steps, ...)

Implementations:

* :class:`FmuModelExchangeUnit`: an FMI 3.0 model-exchange FMU loaded with
  FMPy and integrated over each macro step by an implicit, stiff-capable
  method: SUNDIALS CVODE BDF (the build shipped inside FMPy, the default) or
  Radau IIA of order 5 (scipy).  The master owns the continuous states
  (CasADi's FMUs do not implement ``fmi3GetFMUState``), so save/restore is
  a copy of the state vector (and the inputs) and rollback is exact.  A
  time-varying input polynomial is written into the FMU at every
  right-hand-side evaluation.  Linearisations ``A, B, C, D`` come from the
  FMU's directional derivatives (``fmi3GetDirectionalDerivative``).
* :class:`CasadiUnit`: a native block given as a CasADi function (the
  magnetic interaction), algebraic: outputs are a function of the inputs.
* :class:`ConstantUnit`: fixed outputs (a permanent magnet on a fixed handle).
"""

from __future__ import annotations

import ctypes
import re
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver
from scipy.integrate import solve_ivp

from .algorithms import InputPolynomial, step_map_sensitivity
from .errors import SimulationError
from .fast_cvode import _NUM_LIN_RHS, _NUM_RHS, _NUM_STEPS, _FastCVode

INTEGRATORS = ("cvode", "radau")
"""Integrators for model-exchange FMUs (the README gives the measurement behind the default, CVODE)."""

_SUFFIX = re.compile(r"^(.*)_([xyz])$")


@dataclass(frozen=True)
class Port:
    """A named group of scalar variables: ``size`` values in ``unit``."""

    name: str
    unit: str
    names: tuple[str, ...]
    offset: int = 0

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)


def group_ports(variables: list[tuple[str, str]]) -> dict[str, Port]:
    """Group scalars ``(name, unit)`` into ports; ``a_x, a_y, a_z`` become port ``a``."""
    ports: dict[str, list[tuple[str, str]]] = {}
    for name, unit in variables:
        m = _SUFFIX.match(name)
        key = m.group(1) if m else name
        ports.setdefault(key, []).append((name, unit))
    out: dict[str, Port] = {}
    offset = 0
    for key, members in ports.items():
        if len(members) != 3 and any(_SUFFIX.match(n) for n, _ in members):
            # not a complete xyz triple: keep the scalars as they are
            for name, unit in members:
                out[name] = Port(name, unit, (name,), offset)
                offset += 1
            continue
        units = {u for _, u in members}
        out[key] = Port(key, units.pop(), tuple(n for n, _ in members), offset)
        offset += len(members)
    return out


@dataclass
class UnitStats:
    rhs_evaluations: int = 0
    integrator_steps: int = 0
    steps: int = 0
    directional_derivatives: int = 0


class Unit:
    """Base of all units (see module docstring for the protocol)."""

    name: str
    inputs: dict[str, Port]
    outputs_: dict[str, Port]
    feedthrough: bool = False
    stateful: bool = True
    feedthrough_inputs: set[str] | None = None
    """Scalar inputs that outputs depend on directly (None: all of them when ``feedthrough``)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.stats = UnitStats()
        self.inputs = {}
        self.outputs_ = {}

    @property
    def n_inputs(self) -> int:
        return sum(p.size for p in self.inputs.values())

    @property
    def n_outputs(self) -> int:
        return sum(p.size for p in self.outputs_.values())

    def output_names(self) -> list[str]:
        return [n for p in self.outputs_.values() for n in p.names]

    def initialize(self, t0: float) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def set_inputs(self, u: np.ndarray) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def step(self, t: float, h: float) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def outputs(self) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def save_state(self) -> Any:  # pragma: no cover - interface
        raise NotImplementedError

    def restore_state(self, state: Any) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def discard_state(self, state: Any) -> None:
        """The snapshot ``state`` will not be restored again (units holding FMU states free it)."""

    def set_input_polynomial(self, poly: InputPolynomial) -> None:
        """Follow ``poly`` over the next step; the default holds its mean value (same integral)."""
        self.set_inputs(poly.mean() if poly.degree else poly.coeffs[0])

    def step_sensitivity(self, t: float, h: float, poly: InputPolynomial) -> np.ndarray:
        """``d outputs(t+h) / d poly.end()``, by finite differences of repeated steps (with rollback).

        The unit is left as it was (at ``t``).  Model-exchange FMUs override this
        with their directional derivatives.
        """
        saved = self.save_state()
        base = poly.end()
        y0 = None
        cols = []
        try:
            self.set_input_polynomial(poly)
            self.step(t, h)
            y0 = self.outputs()
            for j in range(len(base)):
                self.restore_state(saved)
                d = 1e-7 * max(1.0, abs(float(base[j])))
                p = InputPolynomial(poly.t_start, poly.h, poly.coeffs.copy(), poly.end_basis)
                p.coeffs[:, j] += poly.end_basis * d
                self.set_input_polynomial(p)
                self.step(t, h)
                cols.append((self.outputs() - y0) / d)
        finally:
            self.restore_state(saved)
            self.discard_state(saved)
        return np.array(cols).T if cols else np.zeros((self.n_outputs, 0))

    def close(self) -> None:
        pass


class FmuModelExchangeUnit(Unit):
    """An FMI 3.0 model-exchange FMU (FMPy) integrated by CVODE over each macro step."""

    def __init__(
        self,
        name: str,
        fmu_path: Path,
        parameters: dict[str, float] | None = None,
        initial_states: np.ndarray | None = None,
        rtol: float = 1e-6,
        max_steps: int = 20000,
        integrator: str = "cvode",
    ) -> None:
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator '{integrator}' (expected {', '.join(INTEGRATORS)})")
        self.integrator = integrator
        super().__init__(name)
        self.fmu_path = Path(fmu_path)
        self.md = read_model_description(str(fmu_path))
        self._tmp = tempfile.mkdtemp(prefix=f"cosim-{name}-")
        self.unzipdir = extract(str(fmu_path), unzipdir=self._tmp)
        weakref.finalize(self, shutil.rmtree, self._tmp, True)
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
        self.feedthrough_inputs = _feedthrough_inputs(self.md, self.inputs)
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

    def _set_time(self, t: float) -> None:
        """CVODE's time callback: the FMU's time and, for a time-varying input, its value at ``t``."""
        assert self.fmu is not None
        self.fmu.setTime(t)
        if self._poly is not None:
            self._write_inputs(self._poly(t))

    def _set_states(self, x: np.ndarray) -> None:
        assert self.fmu is not None
        self._x_c[: self.nx] = x.tolist()
        self.fmu.setContinuousStates(self._x_c, self.nx)

    def _write_inputs(self, u: np.ndarray) -> None:
        assert self.fmu is not None
        n = len(self._in_vrs)
        if not n:
            return
        self._in_buf[:n] = u.tolist()
        self.fmu.fmi3SetFloat64(self.fmu.component, self._in_c, n, self._in_buf, n)

    def set_inputs(self, u: np.ndarray) -> None:
        self._hold()
        self._u[:] = u
        self._write_inputs(self._u)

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
        self._write_inputs(self._u)

    def _rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        assert self.fmu is not None
        if self._poly is not None:
            self.fmu.setTime(t)
            self._write_inputs(self._poly(t))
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
            self._write_inputs(self._u)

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
        solver._set_t(solver._comp, self.t)
        self._count()
        self._check_states(t + h)

    def _check_states(self, t: float) -> None:
        bad = ~np.isfinite(self._x)
        if bad.any():
            k = int(np.argmax(bad))
            raise SimulationError(self.name, self.state_names[k], t, f"state is {self._x[k]} (diverged)")

    def _count(self) -> None:
        assert self.solver is not None
        mem, n, ref = self.solver.cvode_mem, self._counter, self._counter_ref
        _NUM_RHS(mem, ref)
        rhs = n.value
        _NUM_LIN_RHS(mem, ref)  # difference-quotient Jacobian columns are right-hand sides too
        self.stats.rhs_evaluations += rhs + n.value
        _NUM_STEPS(mem, ref)
        self.stats.integrator_steps += n.value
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


class CasadiUnit(Unit):
    """An algebraic native block ``y = f(u)`` given as a CasADi function."""

    feedthrough = True
    stateful = False

    def __init__(
        self, name: str, function: ca.Function, inputs: dict[str, Port], outputs: dict[str, Port]
    ) -> None:
        super().__init__(name)
        self.function = function
        self.inputs = inputs
        self.outputs_ = outputs
        self._u = np.zeros(self.n_inputs)
        self._y = np.zeros(self.n_outputs)
        self._dirty = True
        self._jac: ca.Function | None = None

    def initialize(self, t0: float) -> None:
        self.stats = UnitStats()
        self._dirty = True

    def set_inputs(self, u: np.ndarray) -> None:
        self._u[:] = u
        self._dirty = True

    def step(self, t: float, h: float) -> None:
        self.stats.steps += 1

    def outputs(self) -> np.ndarray:
        if self._dirty:
            self._y = np.asarray(self.function(self._u)).reshape(-1)
            self.stats.rhs_evaluations += 1
            self._dirty = False
        return self._y.copy()

    def jacobian(self) -> np.ndarray:
        """``∂y/∂u`` at the current inputs (CasADi's algorithmic differentiation)."""
        if self._jac is None:
            u: Any = ca.SX.sym("u", self.n_inputs)
            try:
                y = self.function(u)
            except (NotImplementedError, RuntimeError):  # functions that only take MX
                u = ca.MX.sym("u", self.n_inputs)
                y = self.function(u)
            self._jac = ca.Function(f"{self.name}_jac", [u], [ca.densify(ca.jacobian(y, u))])
        self.stats.directional_derivatives += 1
        return np.array(self._jac(self._u).full(), dtype=float).reshape(self.n_outputs, self.n_inputs)

    def save_state(self) -> Any:
        return self._u.copy()

    def restore_state(self, state: Any) -> None:
        self.set_inputs(state)


class ConstantUnit(Unit):
    """A unit with constant outputs and no inputs."""

    stateful = False

    def __init__(self, name: str, outputs: dict[str, Port], values: np.ndarray) -> None:
        super().__init__(name)
        self.outputs_ = outputs
        self._y = np.asarray(values, dtype=float)

    def initialize(self, t0: float) -> None:
        pass

    def set_inputs(self, u: np.ndarray) -> None:
        pass

    def step(self, t: float, h: float) -> None:
        pass

    def outputs(self) -> np.ndarray:
        return self._y.copy()

    def save_state(self) -> Any:
        return None

    def restore_state(self, state: Any) -> None:
        pass


def _feedthrough_inputs(md: Any, inputs: dict[str, Port]) -> set[str]:
    """Names of the inputs some output depends on directly (ModelStructure; none listed: all)."""
    names = {n for port in inputs.values() for n in port.names}
    out: set[str] = set()
    for o in md.outputs:
        out |= names if o.dependencies is None else {d.name for d in o.dependencies} & names
    return out


def ports_from(spec: list[tuple[str, int, str]]) -> dict[str, Port]:
    """Ports from ``(name, size, unit)``; vector ports get ``_x/_y/_z`` scalar names."""
    out: dict[str, Port] = {}
    offset = 0
    for name, size, unit in spec:
        names = (name,) if size == 1 else tuple(f"{name}_{c}" for c in "xyz"[:size])
        out[name] = Port(name, unit, names, offset)
        offset += size
    return out


__all__ = [
    "CasadiUnit",
    "ConstantUnit",
    "FmuModelExchangeUnit",
    "Port",
    "Unit",
    "UnitStats",
    "group_ports",
    "ports_from",
]
