"""FMPy's CVODE solver on an FMU's C functions directly (used by the model-exchange adapter).

FMPy's Python wrappers around every FMI call cost more than the equations of
our small FMUs; the right-hand side, the restart and the step here call the
FMU's C functions and SUNDIALS directly, with the same solver settings.
"""

from __future__ import annotations

import ctypes
from typing import Any

from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv
from fmpy.sundials.libraries import sundials_nvecserial as _nvec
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
        super().__init__(**kwargs)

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
        self._get_x(self._comp, self.px, self.nx)  # the FMU holds the states; nominals are constant
        _cv.CVodeReInit(self.cvode_mem, time, self.x)

    def step(self, t: float, tNext: float) -> tuple[bool, Any, float]:
        tret = _cv.sunrealtype(0.0)
        flag = _cv.CVode(self.cvode_mem, tNext, self.x, ctypes.byref(tret), _cv.CV_NORMAL)
        self._set_x(self._comp, self.px, self.nx)
        if flag < 0:
            info = self.error_info[3] if self.error_info else ""
            raise RuntimeError(f"CVode error (code {flag}): {info}")
        return False, None, tret.value
