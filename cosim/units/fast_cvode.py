"""FMPy's CVODE solver on an FMU's C functions directly (used by the model-exchange adapter).

FMPy's Python wrappers around every FMI call cost more than the equations of
our small FMUs; the right-hand side, the restart and the step here call the
FMU's C functions and SUNDIALS directly, with the same solver settings.

**History across macro steps** (``keep_history``): a model-exchange unit
restarts CVODE at every macro step (order 1, a fresh Jacobian, about 37
integrator steps per 0.5 ms step of the guidance finger).  With
``keep_history`` the restart is skipped when the step starts where the last
one ended (the same time and, bit for bit, the same states: no rollback, no
``set_states``), and every step ends exactly at its end time
(``CVodeSetStopTime``), so that CVODE never integrates past the step on
inputs it does not have yet.  A rollback, a restored state or
:meth:`_FastCVode.forget_history` (a discontinuity: a driver cut) restarts it, and
so does a step that fails on the history: it is retried once from its start after
a restart (``history_retries`` counts them).
The input of the new step must join the old one continuously for the history
to pay: with extrapolation 1 or 2 the input polynomials pass through the
consistent values at the step start; with the zero-order hold each step
starts with a jump and CVODE's error test shrinks its step there instead.
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv
from fmpy.sundials.libraries import sundials_core as _core
from fmpy.sundials.libraries import sundials_nvecserial as _nvec
from fmpy.sundials.sundials_context import SUNContext_PushErrHandler
from fmpy.sundials.sundials_nvector import N_Vector

for _fn in ("CVodeGetNumRhsEvals", "CVodeGetNumSteps", "CVodeGetNumLinRhsEvals"):
    getattr(_cv.sundials_cvode, _fn).argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]
    getattr(_cv.sundials_cvode, _fn).restype = ctypes.c_int
_NV_DATA = _nvec.N_VGetArrayPointer_Serial
_NV_DATA.argtypes = [N_Vector]
_NV_DATA.restype = ctypes.POINTER(ctypes.c_double)
_NUM_RHS = _cv.sundials_cvode.CVodeGetNumRhsEvals
_NUM_LIN_RHS = _cv.sundials_cvode.CVodeGetNumLinRhsEvals
_NUM_STEPS = _cv.sundials_cvode.CVodeGetNumSteps
_CLEAR_ERR_HANDLERS = _core.SUNContext_ClearErrHandlers
_CLEAR_ERR_HANDLERS.argtypes = [ctypes.c_void_p]
_CLEAR_ERR_HANDLERS.restype = ctypes.c_int
_SET_STOP_TIME = _cv.sundials_cvode.CVodeSetStopTime
_SET_STOP_TIME.argtypes = [ctypes.c_void_p, _cv.sunrealtype]
_SET_STOP_TIME.restype = ctypes.c_int


_SET_MAX_HNIL = _cv.sundials_cvode.CVodeSetMaxHnilWarns
_SET_MAX_HNIL.argtypes = [ctypes.c_void_p, ctypes.c_int]
_SET_MAX_HNIL.restype = ctypes.c_int


def set_stop_time(cvode_mem: Any, t_stop: float) -> None:
    """``CVodeSetStopTime``: CVODE does not step past ``t_stop`` [s] (reached, it returns there)."""
    _SET_STOP_TIME(cvode_mem, t_stop)


def quiet(solver: CVodeSolver) -> None:
    """Keep only FMPy's error handler on ``solver`` (it stores the message in ``error_info``, which the
    unit's error reports) and no ``t + h = t`` warnings: SUNDIALS' default handler prints every failure
    on stderr, including those a retry recovers from."""
    _CLEAR_ERR_HANDLERS(solver.sunctx)
    SUNContext_PushErrHandler(solver.sunctx, solver.ehfun_, None)
    _SET_MAX_HNIL(solver.cvode_mem, -1)


class _FastCVode(CVodeSolver):
    """FMPy's CVODE solver with the right-hand side, step and restart calling the FMU's C
    functions directly (FMPy's Python wrappers cost more than the small FMUs' equations).

    An FMU error status inside the right-hand side is kept in ``status`` and makes CVODE
    fail the step (a callback cannot raise through C); the unit reports it after the step.
    """

    def __init__(self, unit: Any, **kwargs: Any) -> None:
        fmu = unit.fmu
        assert fmu is not None
        # FMPy's FMU3Model loads the library as ``fmu.dll`` and declares the argument types on
        # its (cached) ctypes functions: the same function objects its wrappers call.
        dll = fmu.dll
        self._comp = fmu.component
        self._set_t = dll.fmi3SetTime
        self._set_x = dll.fmi3SetContinuousStates
        self._get_x = dll.fmi3GetContinuousStates
        self._get_dx = dll.fmi3GetContinuousStateDerivatives
        self._unit = unit
        self.status = 0
        self.keep_history = False
        """Continue CVODE across macro steps where the states and time join (module docstring)."""
        self.restarts = 0  # CVodeReInit calls
        self.history_retries = 0  # steps that failed on the history and were retried after a restart
        self._resumed: tuple[float, np.ndarray] | None = None  # (t, x) where a step continued the history
        self._t_end = float("nan")  # where the last step ended [s] (nan: no history)
        super().__init__(**kwargs)
        quiet(self)
        self._x_now = np.ctypeslib.as_array(self.px, (self.nx,))  # CVODE's output vector (a view)
        self._x_end = np.full(self.nx, np.nan)
        self._since = [0, 0, 0]  # CVODE's counters already reported since the last restart
        self._n = ctypes.c_long()

    def counts(self) -> tuple[int, int, int]:
        """Right-hand sides, difference-quotient Jacobian right-hand sides and steps since the last
        call (CVODE's counters run from the last restart, which the history skips)."""
        mem, n, ref = self.cvode_mem, self._n, ctypes.byref(self._n)
        now = []
        for fn in (_NUM_RHS, _NUM_LIN_RHS, _NUM_STEPS):
            fn(mem, ref)
            now.append(int(n.value))
        delta = (now[0] - self._since[0], now[1] - self._since[1], now[2] - self._since[2])
        self._since = now
        return delta

    def forget_history(self) -> None:
        """Restart at the next step (after a discontinuity of an input)."""
        self._t_end = float("nan")

    def set_fmu_time(self, t: float) -> int:
        """Set the FMU's time to ``t`` [s] (``fmi3SetTime``); returns the FMI status."""
        return int(self._set_t(self._comp, t))

    def f(self, t: float, y: Any, ydot: Any, user_data: Any) -> int:
        comp, u = self._comp, self._unit
        st = self._set_t(comp, t)
        poly = u.input_polynomial
        if poly is not None:
            u.write_inputs(poly(t))
        st = max(st, self._set_x(comp, _NV_DATA(y), u.nx), self._get_dx(comp, _NV_DATA(ydot), u.nx))
        if st > 1:  # discard, error, fatal
            self.status = max(self.status, st)
            return -1
        return 0

    def reset(self, time: float) -> None:
        """Restart CVODE at ``time`` from the FMU's states, unless the history joins (``keep_history``)."""
        self._get_x(self._comp, self.px, self.nx)  # the FMU holds the states; nominals are constant
        joins = abs(time - self._t_end) <= 1e-12 * max(1.0, abs(time))  # t0 + k h against t + h
        if self.keep_history and joins and np.array_equal(self._x_now, self._x_end):
            self._resumed = (time, self._x_now.copy())
            return
        self._restart(time)

    def _restart(self, time: float) -> None:
        self._resumed = None
        _cv.CVodeReInit(self.cvode_mem, time, self.x)  # also zeroes CVODE's counters
        self.restarts += 1
        self._since = [0, 0, 0]

    def step(self, t: float, tNext: float) -> tuple[bool, Any, float]:
        tret = _cv.sunrealtype(0.0)
        if self.keep_history:  # never past the step: the next step's inputs are not known yet
            _SET_STOP_TIME(self.cvode_mem, tNext)
        self._t_end = float("nan")
        flag = _cv.CVode(self.cvode_mem, tNext, self.x, ctypes.byref(tret), _cv.CV_NORMAL)
        if flag < 0 and self._resumed is not None and self.status <= 1:
            # the history did not survive the input's jump at the step start (a zero-order hold or an
            # extrapolation that does not join the last step's polynomial): restart there and retry once
            t0, x0 = self._resumed
            self._x_now[:] = x0
            self._set_x(self._comp, self.px, self.nx)
            self._restart(t0)
            self.history_retries += 1
            flag = _cv.CVode(self.cvode_mem, tNext, self.x, ctypes.byref(tret), _cv.CV_NORMAL)
        self._resumed = None
        self._set_x(self._comp, self.px, self.nx)
        if flag < 0:
            info = self.error_info[3] if self.error_info else ""
            raise RuntimeError(f"CVode error (code {flag}): {info}")
        if self.keep_history:
            self._t_end = tNext
            self._x_end[:] = self._x_now
        return False, None, tret.value
