"""Any FMI 2.0 or 3.0 model-exchange FMU as a unit: CVODE with root finding and FMI events.

:class:`FmuEventUnit` integrates a foreign model-exchange FMU over each macro step with FMPy's
SUNDIALS CVODE (BDF, the FMU's state nominals scaling the absolute tolerance) and handles the
three kinds of FMI events the way the standard prescribes:

* **state events**: the FMU's event indicators are CVODE's root functions; CVODE stops at a
  sign change, located to its root-finding tolerance;
* **time events**: the next event time the FMU announces ends the integration interval there;
* **step events**: ``completedIntegratorStep`` after every internal CVODE step (when the FMU
  does not declare it unneeded; CVODE then runs in its one-step mode up to the interval's end)
  may ask for an event, handled at that step's end.

At an event the FMU enters event mode, the discrete states are iterated to a fixed point
(``fmi2NewDiscreteStates`` / ``fmi3UpdateDiscreteStates``, at most
:data:`MAX_EVENT_ITERATIONS` rounds), the FMU returns to continuous-time mode and CVODE is
re-initialised from the FMU's (possibly re-initialised) states.  A change of a *discrete*
input is an event at the communication point.  An FMU with no continuous states is advanced
from event to event without an integrator.  A termination request is a
:class:`~cosim.errors.SimulationError` (the run reports it as failed).

The FMU owns its discrete states, so rollback takes the FMU's own snapshot and needs
``canGetAndSetFMUstate`` (see :class:`~cosim.units.fmu_base.FmuUnitBase`).  Inputs are held
over a macro step (an input polynomial is held at its mean, the protocol's default).  The
project's own CasADi FMUs have no events and use the faster
:class:`~cosim.units.fmu_me.FmuModelExchangeUnit` instead.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

import numpy as np
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv

from cosim.errors import SimulationError
from cosim.units.fast_cvode import set_stop_time
from cosim.units.fmi_vars import PortIO
from cosim.units.fmu_base import FmuUnitBase

MAX_EVENT_ITERATIONS = 100
"""Rounds of the discrete-state fixed-point iteration at one event before the step fails."""
MAX_EVENTS_PER_STEP = 10000
"""Events within one macro step before the step fails (chattering, Zeno behaviour)."""
TIME_TOLERANCE = 1e-12
"""Relative tolerance [1] under which an event time and a communication point coincide."""
DEFAULT_RTOL = 1e-6
DEFAULT_MAX_STEPS = 20000


_CV_ONE_STEP = 2  # cvode.h: CVode's itask for one internal step (FMPy defines CV_NORMAL only)
_CV_TSTOP_RETURN = 1  # cvode.h: CVode reached the stop time


class _OneStepCVode(CVodeSolver):
    """FMPy's CVODE with a one-step mode, so that ``completedIntegratorStep`` follows every internal step."""

    def step_by_step(self, t: float, t_next: float, completed: Any) -> tuple[str, float]:
        """Integrate from ``t`` towards ``t_next`` one internal step at a time, calling ``completed()``
        (``completedIntegratorStep``: true for a step event) at each step's end with the FMU's time and
        states there.  Returns why it stopped (``"end"``, ``"state"`` or ``"step"``) and the time reached."""
        self.get_x(self.px, self.nx)
        set_stop_time(self.cvode_mem, t_next)  # never past the interval
        tret = _cv.sunrealtype(0.0)
        while True:
            flag = _cv.CVode(self.cvode_mem, t_next, self.x, ctypes.byref(tret), _CV_ONE_STEP)
            if flag < 0:
                code, func, _file, msg = self.error_info or (flag, "CVode", "", "")
                raise RuntimeError(f"CVode error (code {code}) in {func}: {msg}")
            self.set_time(tret.value)
            self.set_x(self.px, self.nx)
            if flag == _cv.CV_ROOT_RETURN:
                return "state", tret.value
            if completed():
                return "step", tret.value
            if flag == _CV_TSTOP_RETURN or tret.value >= t_next:
                return "end", tret.value


class _NoInput:
    """FMPy's solver calls ``input.apply(t)`` in the root function: the inputs are held."""

    def apply(self, t: float) -> None:
        pass


class FmuEventUnit(FmuUnitBase):
    """A model-exchange FMU (FMI 2.0/3.0) with state, time and step events (module docstring)."""

    interface = "model-exchange"

    rtol: float = DEFAULT_RTOL
    """CVODE's relative tolerance [1] (set before :meth:`initialize`)."""
    max_steps: int = DEFAULT_MAX_STEPS
    """CVODE steps per integration interval at most (set before :meth:`initialize`)."""

    def _configure(self) -> None:
        """State and event-indicator counts, the solver slot."""
        self.nx = int(self.md.numberOfContinuousStates)
        self.nz = int(self.md.numberOfEventIndicators)
        self.needs_step_event = bool(getattr(self.impl, "needsCompletedIntegratorStep", True))
        self.solver: CVodeSolver | None = None
        self._next_event = math.inf
        self._cont_io: PortIO | None = None
        self.event_count = 0
        """State, time, step and input events handled since :meth:`initialize`."""

    # ------------------------------------------------------------------ set-up

    def initialize(self, t0: float) -> None:
        self.event_count = 0
        v2 = self.fmi_version == "2.0"
        fmu = self._start(FMU2Model if v2 else FMU3Model, t0)
        cont = [v for v, d in zip(self._in_vars, self.discrete_inputs, strict=True) if not d]
        self._cont_io = PortIO(fmu, cont, self.fmi_version, self.name)
        self._cont_idx = np.flatnonzero(~self.discrete_inputs)
        self._iterate_events(t0)
        fmu.enterContinuousTimeMode()
        self.solver = None
        if self.nx or self.nz:
            self.solver = (_OneStepCVode if self.nx and self.needs_step_event else CVodeSolver)(
                nx=self.nx,
                nz=self.nz,
                get_x=fmu.getContinuousStates,
                set_x=fmu.setContinuousStates,
                get_dx=fmu.getDerivatives if v2 else fmu.getContinuousStateDerivatives,
                get_z=fmu.getEventIndicators,
                get_nominals=fmu.getNominalsOfContinuousStates,
                set_time=fmu.setTime,
                input=_NoInput(),
                startTime=t0,
                relativeTolerance=self.rtol,
                maxNumSteps=self.max_steps,
            )

    def _iterate_events(self, t: float) -> None:
        """The discrete-state fixed point at an event (the FMU is in event or initialisation mode)."""
        update = self.fmu.newDiscreteStates if self.fmi_version == "2.0" else self.fmu.updateDiscreteStates
        for _ in range(MAX_EVENT_ITERATIONS):
            try:
                need, terminate, _nominals, _values, defined, t_next = update()
            except Exception as exc:  # FMPy's FMICallException on an error status
                raise SimulationError(self.name, "<fmu>", t, f"FMU error at an event: {exc}") from None
            if terminate:
                raise SimulationError(self.name, "<fmu>", t, "the FMU requested termination at an event")
            if not need:
                self._next_event = float(t_next) if defined else math.inf
                return
        raise SimulationError(
            self.name, "<fmu>", t, f"event iteration did not converge in {MAX_EVENT_ITERATIONS} rounds"
        )

    def _event(self, t: float) -> None:
        """Handle an event at ``t`` (continuous-time mode before and after)."""
        self.fmu.enterEventMode()
        self._iterate_events(t)
        self.fmu.enterContinuousTimeMode()
        self.event_count += 1

    # ------------------------------------------------------------------ the protocol

    def set_inputs(self, u: np.ndarray) -> None:
        if self.fmu is None or self._in_io is None or not self._in_io.n:
            self._u[:] = u
            return
        if self.discrete_inputs.any() and not np.array_equal(
            u[self.discrete_inputs], self._u[self.discrete_inputs]
        ):
            self._u[:] = u
            self.fmu.enterEventMode()  # a discrete input changes: an event at the communication point
            self._in_io.write(self._u, self.t)
            self._iterate_events(self.t)
            self.fmu.enterContinuousTimeMode()
            self.event_count += 1
            return
        self._u[:] = u
        assert self._cont_io is not None
        if self._cont_io.n:
            self._cont_io.write(self._u[self._cont_idx], self.t)

    def step(self, t: float, h: float) -> None:
        t_end = t + h
        tol = TIME_TOLERANCE * max(1.0, abs(t_end))
        tc = t
        if self.solver is not None:
            self.solver.reset(t)
        try:
            for _ in range(MAX_EVENTS_PER_STEP):
                tc = self._interval(tc, t_end, tol)
                if tc >= t_end - tol:
                    break
            else:
                raise SimulationError(
                    self.name, "<fmu>", tc, f"more than {MAX_EVENTS_PER_STEP} events in one step"
                )
        except SimulationError:
            raise
        except Exception as exc:  # FMPy: FMICallException, or CVODE's RuntimeError
            raise SimulationError(self.name, "<fmu>", tc, f"FMU or integrator error: {exc}") from None
        self.t = t_end
        self.fmu.setTime(t_end)
        self.stats.steps += 1
        self._check_states(t_end)

    def _interval(self, tc: float, t_end: float, tol: float) -> float:
        """Integrate from ``tc`` to the next event or ``t_end``; handle the event; the time reached."""
        fmu = self.fmu
        t_next, time_event = t_end, False
        if self._next_event <= t_end + tol:
            t_next, time_event = max(min(self._next_event, t_end), tc), True
        step_event = False
        if isinstance(self.solver, _OneStepCVode) and t_next > tc:
            why, tr = self.solver.step_by_step(tc, t_next, lambda: self._completed(fmu))
            state_event, step_event = why == "state", why == "step"
            self.stats.integrator_steps += 1
        elif self.solver is not None and t_next > tc:
            state_event, _, tr = self.solver.step(tc, t_next)
            self.stats.integrator_steps += 1
        else:
            state_event, tr = False, t_next
        fmu.setTime(tr)
        if self.needs_step_event and not isinstance(self.solver, _OneStepCVode):
            step_event = self._completed(fmu)
        time_event = time_event and tr >= t_next - tol
        if state_event or time_event or step_event:
            self._event(tr)
            if self.solver is not None:
                self.solver.reset(tr)  # re-initialise CVODE from the FMU's states
        return t_end if abs(tr - t_end) <= tol else tr

    def _completed(self, tr_of: Any) -> bool:
        """``completedIntegratorStep``: whether the FMU asks for a step event (termination is an error)."""
        step_event, terminate = tr_of.completedIntegratorStep()
        if terminate:
            raise SimulationError(self.name, "<fmu>", self.t, "the FMU requested termination")
        return bool(step_event)

    def _check_states(self, t: float) -> None:
        if not self.nx:
            return
        x = np.ctypeslib.as_array(self.solver.px, (self.nx,)) if self.solver is not None else np.zeros(0)
        bad = ~np.isfinite(x)
        if bad.any():
            k = int(np.argmax(bad))
            raise SimulationError(self.name, f"<state {k}>", t, f"state is {x[k]} (diverged)")

    def save_state(self) -> Any:
        return (self.t, self._u.copy(), self._next_event, self._snapshot())

    def restore_state(self, state: Any) -> None:
        t, u, next_event, handle = state
        self._reset_to(handle)
        self.t, self._next_event = t, next_event
        self._u[:] = u
        self._write_continuous()

    def _write_continuous(self) -> None:
        if self._cont_io is not None and self._cont_io.n:
            self._cont_io.write(self._u[self._cont_idx], self.t)

    def close(self) -> None:
        super().close()
        self.solver = None


__all__ = ["MAX_EVENT_ITERATIONS", "FmuEventUnit"]
