"""The co-simulation master: Jacobi / Gauss-Seidel, extrapolation, iterated coupling, adaptive step.

Every algorithm is described with its equations in ``docs/numerics.md``; in short:

* **Communication points** ``t_n = t0 + n·h`` (fixed step; never accumulated)
  or, adaptive, ``t = t0 + m·q`` with an integer ``m`` and the quantum
  ``q = step / 2^(J+1)``: steps are ``step / 2^j`` and the output grid
  ``t0 + k·step`` is always hit exactly.
* **Inputs over a step** ``[t, t+h]``: a polynomial in ``σ = (τ - t)/h``
  through the end value ``U*`` at ``σ = 1`` and the consistent coupling values
  of the last ``k`` communication points (``k`` = extrapolation order 0, 1, 2;
  ``k = 0`` is the zero-order hold).  ``U*`` is computed from the outputs: in
  **Jacobi** from every unit's outputs extrapolated to ``t+h`` (order ``k``),
  in **Gauss-Seidel** from the outputs the units earlier in ``order`` have
  already produced at ``t+h`` and the others extrapolated.  Left out, ``k`` is
  :data:`~cosim.master.settings.DEFAULT_EXTRAPOLATION` (2) for the explicit coupling of coupled
  units and 0 otherwise (:meth:`MasterSettings.resolved`; ``Result.extrapolation`` says which ran).
  Until ``k + 1`` communication points exist the step is iterated, or, where a unit cannot roll
  back, taken at the order the points allow.
* **Iterated coupling** (``*-iterated``: fixed point; ``newton``): every unit is
  rolled back to ``t`` and the step repeated until the coupling residual
  ``R = G(Y(U*)) - U*`` is below ``coupling_tolerance`` (normalised by the port
  peaks) or ``max_iterations`` sweeps are spent (reported, not silent).  The
  Newton variant solves ``(G_Y S - I) ΔU = -R`` with the network Jacobian
  ``G_Y`` (CasADi AD of the algebraic units) and the units' step-map
  sensitivities ``S`` (FMU directional derivatives and a matrix exponential).
* **Adaptive macro step**: step doubling (one step of ``H`` against two of
  ``H/2``, all units rolled back in between) or the cheap predictor estimate
  (extrapolated against consistent inputs); rejected steps roll every unit
  back; ``step_min ≤ H ≤ step``.

After every step all outputs and states are checked: NaN, inf or a value
beyond ``blowup`` stops the run with a :class:`~cosim.errors.SimulationError`
naming the unit, the variable and the time; the samples recorded so far are
kept in :attr:`Result.outputs`.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from graphlib import CycleError, TopologicalSorter
from typing import Any

import numpy as np

from cosim.core import quantities
from cosim.core.algorithms import InputPolynomial, PortScale, lagrange_weights
from cosim.errors import CosimError, SimulationError
from cosim.master import adaptive, capabilities, cheap, error_estimate, monolithic, newton
from cosim.master.settings import Connection, LimitMonitor, MasterSettings
from cosim.units import Unit

_HOLD = np.ones((1, 1))  # the input "polynomial" of the zero-order hold


def _si(unit: str) -> str:
    """The SI dimension of a unit string (ports with the same dimension share an error scale)."""
    try:
        return str(quantities.parse(unit).dims)
    except Exception:  # an unparsable unit: its own group
        return unit


@dataclass
class Result:
    time: np.ndarray
    outputs: dict[str, np.ndarray]  # "unit.port" -> (time, size)
    units: dict[str, str]  # "unit.port" -> unit string
    status: str
    message: str
    wall_time: float
    stats: dict[str, Any] = field(default_factory=dict)
    events: dict[str, float] = field(default_factory=dict)
    algorithm: str = ""  # the algorithm that ran ("auto" resolved)
    extrapolation: int = 0  # the extrapolation order that ran (the default resolved)


@dataclass
class _Step:
    """What one macro step produced (before it is accepted)."""

    Y: np.ndarray  # stacked outputs of the stateful units at t + h
    U: np.ndarray  # consistent stacked inputs at t + h
    estimate: float  # normalised |U* - U|: how far the inputs used were from the consistent ones
    iterations: int
    converged: bool
    residual: float


@dataclass
class _Counters:
    accepted: int = 0
    rejected: int = 0
    sweeps: int = 0
    extra_sweeps: int = 0
    not_converged: int = 0
    max_residual: float = 0.0
    max_estimate: float = 0.0
    jacobian_updates: int = 0
    smallest: float = math.inf
    largest: float = 0.0
    below_tolerance_failures: int = 0
    rejected_sweeps: int = 0
    sum_estimate: float = 0.0


class Master:
    """Steps ``units`` coupled by ``connections`` with ``settings`` (module docstring).

    The public API beside :meth:`run`: :meth:`start` (instantiate and make the inputs
    consistent), :meth:`network` (the algebraic units and every input from the current outputs),
    :meth:`record` (the outputs of every unit as one row), :meth:`split_records`, :meth:`input_sources`,
    :meth:`inputs_of` and :meth:`outputs_of`: what a solver that drives the units itself (the
    monolithic reference, :mod:`cosim.verification.reference`) needs.
    """

    def __init__(
        self,
        units: list[Unit],
        connections: list[Connection],
        settings: MasterSettings,
        fixed_inputs: dict[tuple[str, str], np.ndarray] | None = None,
        monitors: list[LimitMonitor] | None = None,
    ) -> None:
        settings.check()
        self.monitors = list(monitors or [])
        self.events: dict[str, float] = {}
        self.units = {u.name: u for u in units}
        self.settings = settings
        self.connections = connections
        self.stateful = [u for u in units if u.stateful and u.n_inputs + u.n_outputs > 0]
        if settings.order:
            rank = {name: k for k, name in enumerate(settings.order)}
            self.stateful.sort(key=lambda u: rank.get(u.name, len(rank)))
        # stacked outputs Y and inputs U of the stateful units; per-unit entries are views
        self._yslice: dict[str, slice] = {}
        self._uslice: dict[str, slice] = {}
        ny = nu = 0
        for u in self.stateful:
            self._yslice[u.name] = slice(ny, ny + u.n_outputs)
            self._uslice[u.name] = slice(nu, nu + u.n_inputs)
            ny, nu = ny + u.n_outputs, nu + u.n_inputs
        self._Y = np.zeros(ny)
        self._U = np.zeros(nu)
        self._y: dict[str, np.ndarray] = {}
        self._u: dict[str, np.ndarray] = {}
        for u in units:
            if u.name in self._yslice:
                self._y[u.name] = self._Y[self._yslice[u.name]]
                self._u[u.name] = self._U[self._uslice[u.name]]
            else:
                self._y[u.name] = np.zeros(u.n_outputs)
                self._u[u.name] = np.zeros(u.n_inputs)
        self._sources: dict[str, list[tuple[slice, str, slice]]] = {u.name: [] for u in units}
        for c in connections:
            sp = self.units[c.src_unit].outputs_[c.src_port]
            dp = self.units[c.dst_unit].inputs[c.dst_port]
            self._sources[c.dst_unit].append((dp.slice, c.src_unit, sp.slice))
        for (unit, port), value in (fixed_inputs or {}).items():
            self._u[unit][self.units[unit].inputs[port].slice] = value
        algebraic = [u for u in units if u.feedthrough and not u.stateful]
        graph = {
            u.name: {src for _, src, _ in self._sources[u.name] if self.units[src] in algebraic}
            for u in algebraic
        }
        try:
            self.algebraic = [self.units[n] for n in TopologicalSorter(graph).static_order()]
        except CycleError as exc:
            raise CosimError(f"algebraic loop between feedthrough units: {exc.args[1]}") from None
        self._ft_stateful = [u for u in self.stateful if self._loops_through(u)]
        self._upstream = {u.name: self._algebraic_upstream(u) for u in self.stateful}

        def scale(units: list[Unit], kind: str) -> PortScale:
            ports = [p for u in units for p in getattr(u, kind).values()]
            return PortScale([p.size for p in ports], [_si(p.unit) for p in ports])

        self._yscale = scale(self.stateful, "outputs_")
        self._uscale = scale(self.stateful, "inputs")
        self._ascale = scale(self.algebraic, "outputs_")
        self._hist: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._S: tuple[Any, np.ndarray] | None = None  # cached Newton step-map sensitivities
        self._n = _Counters()
        self._coupling = settings.coupling
        self._gs = settings.sweep == "gauss-seidel"
        self.algorithm = settings.algorithm
        if self.algorithm == "auto":  # monolithic unless a unit needs co-simulation
            auto_mono = monolithic.chooses_monolithic(self)
            self.algorithm = "monolithic" if auto_mono else monolithic.FALLBACK
            self._coupling, self._gs = ("monolithic", False) if auto_mono else ("explicit", True)
        coupled = any(self._sources[u.name] for u in self.stateful)
        self.settings = settings = settings.resolved(self._coupling, coupled)
        capabilities.check(units, settings)
        self._x = int(settings.extrapolation or 0)  # the extrapolation order that runs
        # the start-up of extrapolation (too few communication points yet) iterates where every unit
        # can roll back, else it steps explicitly at the order the points allow (docs/numerics.md)
        self._rollback = all(getattr(u, "can_rollback", True) for u in self.stateful)
        self.extra_stats: dict[str, int] = {}  # counters of the monolithic system
        self.coupling_estimate: error_estimate.SampledDoubling | None = None  # fixed-step runs

    def input_sources(self, unit: str) -> list[tuple[slice, str, slice]]:
        """Where the connected inputs of ``unit`` come from: ``(input slice, source unit, output slice)``."""
        return list(self._sources[unit])

    def inputs_of(self, unit: str) -> np.ndarray:
        """The input vector of ``unit`` (a live view: :meth:`network` updates it)."""
        return self._u[unit]

    def outputs_of(self, unit: str) -> np.ndarray:
        """The output vector of ``unit`` (a live view: assigning into it feeds :meth:`network`)."""
        return self._y[unit]

    def split_records(self, data: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, str]]:
        """Rows of :meth:`record` (``(time, all outputs)``) as ``"unit.port" -> (time, size)``
        arrays (views of ``data``), and the unit of each."""
        outputs: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        col = 0
        for name, unit in self.units.items():
            for port in unit.outputs_.values():
                outputs[f"{name}.{port.name}"] = data[:, col + port.offset : col + port.offset + port.size]
                units[f"{name}.{port.name}"] = port.unit
            col += unit.n_outputs
        return outputs, units

    def _algebraic_upstream(self, unit: Unit) -> list[Unit]:
        """The algebraic units the inputs of ``unit`` depend on, directly or through other algebraic
        units, in evaluation order (a Gauss-Seidel sweep refreshes only these before ``unit``)."""
        algebraic = {a.name for a in self.algebraic}
        needed: set[str] = set()
        todo = [src for _, src, _ in self._sources[unit.name] if src in algebraic]
        while todo:
            name = todo.pop()
            if name not in needed:
                needed.add(name)
                todo.extend(src for _, src, _ in self._sources[name] if src in algebraic)
        return [a for a in self.algebraic if a.name in needed]

    def _loops_through(self, unit: Unit) -> bool:
        """Does an output of the stateful ``unit`` depend directly on one of its connected inputs?"""
        if not unit.feedthrough:
            return False
        flat = [n for p in unit.inputs.values() for n in p.names]
        connected = {flat[j] for dst, _, _ in self._sources[unit.name] for j in range(len(flat))[dst]}
        ft = unit.feedthrough_inputs
        return bool(connected) if ft is None else bool(connected & ft)

    # ------------------------------------------------------------------ the coupling network

    def _gather(self, unit: Unit) -> np.ndarray:
        u = self._u[unit.name]
        for dst, src, sl in self._sources[unit.name]:
            u[dst] = self._y[src][sl]
        return u

    def _refresh_algebraic(self, units: list[Unit] | None = None) -> None:
        """Evaluate the algebraic ``units`` (default: all) in order from the current outputs."""
        for unit in self.algebraic if units is None else units:
            unit.set_inputs(self._gather(unit))
            self._y[unit.name][:] = unit.outputs()

    def network(self) -> np.ndarray:
        """``G(Y)``: the algebraic units and every stateful unit's inputs from the current ``_Y``."""
        self._refresh_algebraic()
        for unit in self.stateful:
            self._gather(unit)
        return self._U

    def _poly(self, t: float, h: float, inv: np.ndarray, end: np.ndarray, past: list[np.ndarray]) -> Any:
        values = np.vstack([end, *past]) if past else end[None, :]
        return InputPolynomial(t, h, inv @ values, inv[:, 0].copy())

    # ------------------------------------------------------------------ one macro step

    def _save(self) -> dict[str, Any]:
        return {u.name: u.save_state() for u in self.stateful}

    def _restore(self, saved: dict[str, Any]) -> None:
        for u in self.stateful:
            u.restore_state(saved[u.name])

    def _discard(self, saved: dict[str, Any]) -> None:
        for u in self.stateful:
            u.discard_state(saved[u.name])

    def _step_units(
        self,
        t: float,
        h: float,
        k: int,
        inv: np.ndarray,
        Ustar: np.ndarray,
        gauss_seidel: bool,
        Yext: np.ndarray,
        first_known: bool = False,
    ) -> None:
        """One sweep over the stateful units from their states at ``t``.

        Jacobi: every unit gets ``Ustar`` (its end values); Gauss-Seidel: each unit's end
        value is recomputed (written into ``Ustar``) from the outputs produced so far."""
        past = self._hist[-k:][::-1] if k else []
        if gauss_seidel:
            self._Y[:] = Yext
        for j, unit in enumerate(self.stateful):
            us = self._uslice[unit.name]
            if gauss_seidel and not (j == 0 and first_known):
                self._refresh_algebraic(self._upstream[unit.name])
                Ustar[us] = self._gather(unit)
            if k:
                unit.set_input_polynomial(self._poly(t, h, inv, Ustar[us], [p[2][us] for p in past]))
            else:
                unit.set_inputs(Ustar[us])
            unit.step(t, h)
            if gauss_seidel:
                self._y[unit.name][:] = unit.outputs()
        if not gauss_seidel:
            for unit in self.stateful:
                self._y[unit.name][:] = unit.outputs()
        self._n.sweeps += 1
        self._check_stateful(t + h)

    def _advance(self, t: float, h: float) -> _Step:
        """Advance every unit from ``t`` (the last history point) to ``t + h``."""
        avail = len(self._hist)
        kx = min(self._x, avail - 1)  # order of the output extrapolation to t + h
        startup = kx < self._x and self._rollback  # too few points yet: iterate
        iterated = self._coupling != "explicit" or startup
        k = min(self._x, avail) if iterated else kx  # past points of the input polynomials
        t_last, Y_last, U_last = self._hist[-1]
        if kx:
            pts = self._hist[-(kx + 1) :]
            w = lagrange_weights(np.array([p[0] for p in pts]), t + h)
            Yext = sum(wi * p[1] for wi, p in zip(w, pts, strict=True))
        else:
            Yext = Y_last
        if k:
            sig = np.array([1.0] + [(p[0] - t) / h for p in self._hist[-k:][::-1]])
            inv = np.linalg.inv(np.vander(sig, len(sig), increasing=True))
        else:
            inv = _HOLD
        gs = self._gs
        saved = self._save() if iterated else None
        if kx and not gs:
            self._Y[:] = Yext
            Ustar = self.network().copy()
        else:  # hold: the consistent values at t (Gauss-Seidel recomputes all but the first unit's)
            Ustar = U_last.copy()
        self._step_units(t, h, k, inv, Ustar, gs, Yext, first_known=(k == 0))
        iterations, converged, residual = 1, True, 0.0
        if saved is not None:
            Ustar, iterations, converged, residual = self._iterate(t, h, k, inv, Ustar, Yext, saved)
        Ucons = self.network().copy()
        if self._ft_stateful:  # outputs that see their own inputs: one more pass at t + h
            for unit in self._ft_stateful:
                unit.set_inputs(Ucons[self._uslice[unit.name]])
                self._y[unit.name][:] = unit.outputs()
            Ucons = self.network().copy()
            self._check_stateful(t + h)
        for unit in self.algebraic:  # the stateful outputs were checked after the sweep
            self._check_unit(unit.name, t + h)
        estimate = self._uscale.norm(Ustar - Ucons, Ucons, Ustar)
        return _Step(self._Y.copy(), Ucons, estimate, iterations, converged, residual)

    def _iterate(
        self,
        t: float,
        h: float,
        k: int,
        inv: np.ndarray,
        Ustar: np.ndarray,
        Yext: np.ndarray,
        saved: dict[str, Any],
    ) -> tuple[np.ndarray, int, bool, float]:
        """Repeat the step from the ``saved`` states until the coupling residual is below
        ``coupling_tolerance`` or ``max_iterations`` sweeps are spent.

        Returns the last end values ``U*``, the number of sweeps, whether it converged and the
        last residual."""
        s = self.settings
        iterations, converged = 1, True
        r_prev = math.inf
        while True:
            Ucons = self.network().copy()
            residual = self._uscale.norm(Ucons - Ustar, Ucons)
            if residual <= s.coupling_tolerance:
                break
            if iterations >= s.max_iterations:
                converged = False
                break
            self._restore(saved)
            if self._coupling == "newton":
                Ustar = newton.update(self, t, h, k, inv, Ustar, Ucons, residual > 0.5 * r_prev)
                self._step_units(t, h, k, inv, Ustar, False, Yext)
            elif self._gs:
                self._step_units(t, h, k, inv, Ustar, True, self._Y.copy())
            else:
                Ustar = Ucons
                self._step_units(t, h, k, inv, Ustar, False, Yext)
            r_prev = residual
            iterations += 1
        self._discard(saved)
        return Ustar, iterations, converged, residual

    # ------------------------------------------------------------------ checks and monitors

    def _check_stateful(self, t: float) -> None:
        y = self._Y
        if np.isfinite(y).all() and not (np.abs(y) > self.settings.blowup).any():
            return
        for unit in self.stateful:
            self._check_unit(unit.name, t)

    def _check_unit(self, name: str, t: float) -> None:
        y = self._y[name]
        limit = self.settings.blowup
        bad = ~np.isfinite(y) | (np.abs(y) > limit)
        if bad.any():
            j = int(np.argmax(bad))
            var = self.units[name].output_names()[j]
            what = "is not finite" if not np.isfinite(y[j]) else f"exceeds {limit:g} (blow-up)"
            hint = ""
            if self.settings.coupling == "explicit" and not self.settings.adaptive:
                hint = (
                    f"; the explicit {self.settings.algorithm} coupling diverges at this macro step "
                    f"({self.settings.step:g} s): use a smaller step, an iterated algorithm or adaptive"
                )
            raise SimulationError(name, var, t, f"output {what}: {y[j]}{hint}")

    def _check(self, t: float) -> None:
        self._check_stateful(t)
        for unit in self.algebraic:
            self._check_unit(unit.name, t)

    def _watch(self, t: float) -> bool:
        """Apply the limit monitors at time ``t``; True when the run must stop."""
        stop = False
        for mon in self.monitors:
            unit = self.units[mon.unit]
            value = float(self._y[mon.unit][unit.outputs_[mon.output].slice][0])
            if value >= 0.0:
                continue
            key = f"{mon.unit}.{mon.output}"
            self.events.setdefault(f"limit_violated:{key}", t)
            if mon.policy == "stop":
                stop = True
            elif mon.policy == "cut" and f"driver_cut:{mon.unit}" not in self.events:
                self.events[f"driver_cut:{mon.unit}"] = t
                self._u[mon.unit][unit.inputs[mon.cut_input].slice] = 0.0
                for u in self.stateful:  # a discontinuity: no integrator continues across it
                    forget = getattr(getattr(u, "solver", None), "forget_history", None)
                    if forget is not None:
                        forget()
                # a discontinuity: restart the extrapolation from the new consistent values
                self._Y[:] = self._hist[-1][1]
                self._hist = [(t, self._hist[-1][1], self.network().copy())]
        return stop

    # ------------------------------------------------------------------ the run

    def _push(self, t: float, step: _Step) -> None:
        self._hist.append((t, step.Y, step.U))
        if len(self._hist) > 3:
            del self._hist[0]

    def _accept(
        self,
        t: float,
        h: float,
        step: _Step,
        push: bool = True,
        count: bool = True,
        estimate: float | None = None,
    ) -> None:
        if push:
            self._push(t, step)
        self._yscale.update(step.Y)
        self._uscale.update(step.U)
        n = self._n
        n.accepted += int(count)
        n.extra_sweeps += step.iterations - 1
        est = step.estimate if estimate is None else estimate
        n.max_estimate = max(n.max_estimate, est)
        n.sum_estimate += est
        n.max_residual = max(n.max_residual, step.residual)
        n.smallest, n.largest = min(n.smallest, h), max(n.largest, h)
        if not step.converged:
            n.not_converged += 1
            self.events.setdefault("coupling_not_converged", t)

    def _outputs_vector(self) -> np.ndarray:
        return np.concatenate([self._Y] + [self._y[u.name] for u in self.algebraic])

    def _keeps_history(self) -> bool:
        """Do the model-exchange units continue CVODE across macro steps?  Where it pays: explicit
        coupling with extrapolation (inputs that join from step to step) on a fixed step (an
        iterated or adaptive step rolls back and restarts anyway)."""
        s = self.settings
        explicit = self._coupling == "explicit" and not s.adaptive
        return s.cvode_history and self._x > 0 and explicit

    def start(self) -> None:
        """Initialise every unit at the start time and make outputs and inputs consistent."""
        s = self.settings
        for unit in self.units.values():
            if hasattr(unit, "cvode_history"):  # model-exchange units (cosim.units.fast_cvode)
                unit.cvode_history = self._keeps_history()
            unit.initialize(s.start_time)
            if not unit.feedthrough or unit.stateful:  # constants and state outputs
                unit.set_inputs(self._u[unit.name])
                self._y[unit.name][:] = unit.outputs()
        self.network()
        for unit in self.stateful:
            unit.set_inputs(self._u[unit.name])
            self._y[unit.name][:] = unit.outputs()
        U0 = self.network().copy()
        self._hist = [(s.start_time, self._Y.copy(), U0)]
        self._yscale.update(self._Y)
        self._uscale.update(U0)
        self._ascale.update(np.concatenate([self._y[u.name] for u in self.algebraic] or [np.zeros(0)]))
        self._S = None
        self._n = _Counters()

    def run(self) -> Result:
        s = self.settings
        n_steps = int(round((s.stop_time - s.start_time) / s.step))
        if n_steps < 1:
            raise CosimError(
                f"stop time {s.stop_time} s is not after start time {s.start_time} s by a macro step {s.step} s"
            )
        wall0 = _time.perf_counter()
        self.start()
        records_t = [s.start_time]
        records = [self.record()]
        status, message = "ok", ""
        try:
            self._check(s.start_time)
            if self.algorithm == "monolithic":
                status = monolithic.run(self, n_steps, records_t, records)
            elif s.adaptive:
                status = adaptive.run(self, n_steps, records_t, records)
            else:
                status = self._run_fixed(n_steps, records_t, records)
        except SimulationError as exc:
            status, message = "failed", str(exc)  # the samples up to the last good step are kept
        if status == "stopped" or (self.events and status == "ok"):
            message = "; ".join(f"{k_} at t = {v:.6g} s" for k_, v in self.events.items())
        if self._n.not_converged and status != "failed":
            message = (message + "; " if message else "") + (
                f"coupling did not converge in {s.max_iterations} iterations at {self._n.not_converged} "
                f"steps (largest residual {self._n.max_residual:.3g} > {s.coupling_tolerance:g})"
            )
        wall = _time.perf_counter() - wall0
        result = self._result(records_t, records, status, message, wall)
        return error_estimate.verdict(result)

    def record(self) -> np.ndarray:
        """The current outputs of every unit, concatenated in unit order (one recorded row)."""
        return np.concatenate([self._y[n] for n in self.units])

    def _record_fixed(
        self, k: int, n_steps: int, stopped: bool, records_t: list[float], records: list[np.ndarray]
    ) -> bool:
        """Record the end of fixed step ``k`` of ``n_steps`` if a monitor ``stopped`` the run, at every
        ``record_every``-th step and at the last; returns ``stopped``."""
        if stopped or (k + 1) % self.settings.record_every == 0 or k + 1 == n_steps:
            records_t.append(self.settings.start_time + (k + 1) * self.settings.step)
            records.append(self.record())
        return stopped

    def _run_fixed(self, n_steps: int, records_t: list[float], records: list[np.ndarray]) -> str:
        s = self.settings
        h = s.step
        # the sampled step of 2h rolls every unit back: none with a unit that cannot roll back
        rollback = self._rollback
        sampler = error_estimate.SampledDoubling(n_steps, self._x + 1, s.error_samples if rollback else 0)
        self.coupling_estimate = sampler
        pending: np.ndarray | None = None  # outputs of the sampled step of 2h, compared after two of h
        # nothing to couple: the per-step fast path (cosim.master.cheap), flushed before the general one
        fast = cheap.FastSteps(self, records_t, records, n_steps) if cheap.applies(self) else None
        sampled = sorted(range(0, n_steps - 1, sampler.every)) if fast and sampler.every else []
        k = -1
        while k + 1 < n_steps:
            k += 1
            if fast is not None:
                if pending is None and k not in sampled:  # the fast loop up to the next sampled step
                    k = fast.run(k, next((j for j in sampled if j > k), n_steps)) - 1
                    continue
                fast.flush()
            t = s.start_time + k * h
            t_next = s.start_time + (k + 1) * h
            if sampler.due(k):
                pending = error_estimate.double_step(self, t, h)
            self._accept(t_next, h, self._advance(t, h))
            if pending is not None and sampler.due(k - 1):
                sampler.add(error_estimate.difference(self, pending))
                pending = None
            stopped = bool(self.monitors) and self._watch(t_next)
            if self._record_fixed(k, n_steps, stopped, records_t, records):
                return "stopped"
        if fast is not None:
            fast.flush()
        return "ok"

    def _result(
        self, records_t: list[float], records: list[np.ndarray], status: str, message: str, wall: float
    ) -> Result:
        outputs, units = self.split_records(np.array(records))
        n = self._n
        every = self.units.values()
        stats: dict[str, Any] = {
            "macro_steps": n.accepted,
            "rejected_steps": n.rejected,
            # right-hand sides of the integrated units, Jacobian difference quotients included
            "rhs_evaluations": sum(u.stats.rhs_evaluations for u in every if u.stateful),
            "algebraic_evaluations": sum(u.stats.rhs_evaluations for u in every if not u.stateful),
            "integrator_steps": sum(u.stats.integrator_steps for u in every),
            "coupling_iterations": n.extra_sweeps,
            "coupling_sweeps": n.sweeps,
            "rejected_sweeps": n.rejected_sweeps,
            "coupling_not_converged": n.not_converged,
            "max_coupling_residual": n.max_residual,
            "unit_steps": sum(u.stats.steps for u in self.stateful),
            "directional_derivatives": sum(u.stats.directional_derivatives for u in every),
            "jacobian_updates": n.jacobian_updates,
            "max_error_estimate": n.max_estimate,
            "sum_error_estimate": n.sum_estimate,
            "smallest_step": n.smallest if math.isfinite(n.smallest) else 0.0,
            "largest_step": n.largest,
            "tolerance_not_met": n.below_tolerance_failures,
        }
        stats.update(self.extra_stats)
        stats.update(error_estimate.run_stats(self))  # fixed-step co-simulation: the coupling error
        result = Result(np.array(records_t), outputs, units, status, message, wall, stats)
        result.events = dict(self.events)
        result.algorithm = self.algorithm
        result.extrapolation = self._x
        return result

    def close(self) -> None:
        for unit in self.units.values():
            unit.close()


__all__ = ["Master", "Result"]
