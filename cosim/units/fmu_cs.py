"""Co-simulation FMUs (FMI 2.0 and 3.0) as units of the master, stepped with ``doStep``.

A co-simulation FMU brings its own solver: the master sets its inputs, calls
``doStep(t, h)`` and reads its outputs.  Ports of every numeric type are real ports with the
conversions of :mod:`cosim.units.fmi_vars`.  Rollback uses the FMU's own state snapshots
(``fmi2GetFMUstate`` / ``fmi3GetFMUState``); an FMU without ``canGetAndSetFMUstate`` can run
only with the explicit fixed-step algorithms, and the master refuses the others when it is set
up (:attr:`~cosim.units.fmu_base.FmuUnitBase.can_rollback`).  An FMU that cannot handle a
variable communication step (FMI 2.0 ``canHandleVariableCommunicationStepSize = false``) is
refused by the adaptive step the same way (:attr:`variable_step`).

``doStep`` outcomes: ``discard`` (the FMU could not complete the step) is a
:class:`~cosim.errors.SimulationError`, which the adaptive step answers by rejecting the step
and retrying a smaller one, and a fixed-step run reports as failed; a requested termination is
a failure too.  The FMU is instantiated without early return (FMI 3.0
``earlyReturnAllowed = false``); should it still return early at ``lastSuccessfulTime < t + h``
without asking to terminate, the remaining interval is stepped again until ``t + h``.

Inputs: FMI co-simulation FMUs see piecewise-constant inputs (this adapter does not use
``canInterpolateInputs``), so an extrapolated input polynomial is given as its mean over the
step (the constant with the same integral); with extrapolation the coupling error of such a
unit is therefore of second order at best (docs/numerics.md).  The step-map sensitivity needed
by the Newton coupling is computed by finite differences of repeated steps with rollback
(:meth:`cosim.units.protocol.Unit.step_sensitivity`).

The per-step path (``set_inputs``, ``step``, ``outputs``) calls the FMU's C functions directly
with preallocated buffers (benchmarks/bench_cheap_units.py measures it against FMPy's own loop).
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from typing import Any

import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from cosim.errors import SimulationError
from cosim.units.fmu_base import FmuUnitBase

MAX_EARLY_RETURNS = 1000
"""Repeated doStep calls after early returns within one macro step before the step fails."""
_STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")


class FmuCoSimulationUnit(FmuUnitBase):
    """An FMI 2.0 or 3.0 co-simulation FMU (module docstring)."""

    interface = "co-simulation"

    def _configure(self) -> None:
        """Variable communication steps, the doStep buffers."""
        self.variable_step = self.fmi_version == "3.0" or bool(
            getattr(self.impl, "canHandleVariableCommunicationStepSize", True)
        )
        self._keep = int(not self.can_rollback)  # noSetFMUStatePriorToCurrentPoint
        self._event = ctypes.c_bool()
        self._terminate = ctypes.c_bool()
        self._early = ctypes.c_bool()
        self._last = ctypes.c_double()
        self._refs = tuple(ctypes.byref(x) for x in (self._event, self._terminate, self._early, self._last))

    def initialize(self, t0: float) -> None:
        fmu = self._start(FMU2Slave if self.fmi_version == "2.0" else FMU3Slave, t0)
        self._comp = fmu.component
        self._do_step = fmu.dll.fmi2DoStep if self.fmi_version == "2.0" else fmu.dll.fmi3DoStep

    def set_inputs(self, u: np.ndarray) -> None:
        self._u[:] = u
        if self._in_io is not None and self._in_io.n:
            self._in_io.write(self._u, self.t)

    def step(self, t: float, h: float) -> None:
        if self.fmi_version == "2.0":
            st = self._do_step(self._comp, t, h, self._keep)
            if st > 1:
                self._failed(st, t)
        else:
            self._step3(t, h)
        self.t = t + h
        self.stats.steps += 1

    def fast_step(self, rows: np.ndarray, sl: slice) -> Callable[[float, float, int], None] | None:
        """``step(t, h, i)``: one macro step from ``t`` with its outputs written into ``rows[i, sl]``,
        everything bound (FMI 2.0 and 3.0, Float64 outputs, ``rows`` a C-contiguous float64 block):
        the master's per-step fast path (:mod:`cosim.master.cheap`); None otherwise.  The FMU's
        ``get`` writes straight into the row (a ctypes array over its memory, one per row), and the
        C calls are those of :meth:`step` and :meth:`outputs`; an FMI 3.0 step that returns early,
        fails or asks to terminate is finished by the general path."""
        io = self._out_io
        if io is None or io._real is None or not self._row_block(rows, sl):
            return None
        do_step, comp, keep, stats = self._do_step, self._comp, self._keep, self.stats
        g = io._real
        get, vrs, n = g.get, g.vrs, len(g.index)
        if sl.stop - sl.start != n:
            return None
        row = ctypes.c_double * n
        base, stride = rows.ctypes.data, rows.strides[0]
        bufs = [row.from_address(base + i * stride + sl.start * 8) for i in range(rows.shape[0])]
        if self.fmi_version == "2.0":

            def step(t: float, h: float, i: int) -> None:
                st = do_step(comp, t, h, keep)
                if st > 1:
                    self._failed(st, t)
                self.t = t + h
                stats.steps += 1
                if get(comp, vrs, n, bufs[i]) > 1:
                    io.read(self.t)  # raises, naming the variables

            return step
        refs, early, terminate = self._refs, self._early, self._terminate

        def step3(t: float, h: float, i: int) -> None:
            t_end = t + h
            st = do_step(comp, t, t_end - t, keep, *refs)
            if st > 1 or terminate.value or early.value:
                t_next = self._outcome3(st, t, t_end)
                if t_next is not None:
                    self._step_until(t_next, t_end)
            self.t = t_end
            stats.steps += 1
            if get(comp, vrs, n, bufs[i], n) > 1:
                io.read(self.t)  # raises, naming the variables

        return step3

    @staticmethod
    def _row_block(rows: np.ndarray, sl: slice) -> bool:
        """Can the FMU write its outputs into ``rows[i, sl]`` directly (float64, rows contiguous)?"""
        return (
            rows.dtype == np.float64
            and rows.ndim == 2
            and rows.flags.c_contiguous
            and sl.step in (None, 1)
            and 0 <= sl.start <= sl.stop <= rows.shape[1]
        )

    def _step3(self, t: float, h: float) -> None:
        self._step_until(t, t + h)

    def _step_until(self, t: float, t_end: float) -> None:
        """``doStep`` from ``t`` until ``t_end`` (FMI 3.0), again after every early return."""
        for _ in range(MAX_EARLY_RETURNS):
            st = self._do_step(self._comp, t, t_end - t, self._keep, *self._refs)
            t_next = self._outcome3(st, t, t_end)
            if t_next is None:
                return
            t = t_next  # returned early: step the rest of the interval
        raise SimulationError(self.name, "<fmu>", t, f"{MAX_EARLY_RETURNS} early returns in one macro step")

    def _outcome3(self, st: int, t: float, t_end: float) -> float | None:
        """After an FMI 3.0 ``doStep`` from ``t``: None when the step reached ``t_end``, else the time
        it returned early at; failures and termination requests raise."""
        if st > 1:
            self._failed(st, t)
        if self._terminate.value:
            raise SimulationError(
                self.name, "<fmu>", self._last.value, "the FMU requested termination in doStep"
            )
        if not self._early.value or self._last.value >= t_end:
            return None
        if self._last.value <= t:
            raise SimulationError(self.name, "<fmu>", t, "doStep returned early without progress")
        return float(self._last.value)

    def _failed(self, status: int, t: float) -> None:
        label = _STATUS[status] if 0 <= status < len(_STATUS) else str(status)
        what = "discarded the step (a smaller step may succeed)" if status == 2 else f"status {label}"
        raise SimulationError(self.name, "<fmu>", t, f"doStep {what}")

    def save_state(self) -> Any:
        return (self.t, self._u.copy(), self._snapshot())

    def restore_state(self, state: Any) -> None:
        t, u, handle = state
        self._reset_to(handle)
        self.t = t
        self.set_inputs(u)


__all__ = ["FmuCoSimulationUnit"]
