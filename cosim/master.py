"""The co-simulation master v1: fixed macro step, Jacobi or Gauss-Seidel.

Time is ``t_k = t0 + k·h`` (never accumulated).  Each macro step:

* **Jacobi**: every stateful unit receives inputs computed from the outputs
  at ``t_k`` (zero-order hold) and advances to ``t_{k+1}``; then the outputs at
  ``t_{k+1}`` are gathered and the algebraic (feedthrough) units re-evaluated
  in dependency order.
* **Gauss-Seidel**: stateful units advance one after another in the scene's
  ``order``; before each, the algebraic units are re-evaluated so that the unit
  sees the outputs its predecessors have already produced at ``t_{k+1}``.

After every step all outputs and states are checked: NaN, inf or a value
beyond ``blowup`` stops the run with a :class:`~cosim.errors.SimulationError`
naming the unit, the variable and the time; the samples recorded so far are
kept in :attr:`Result.outputs`.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from graphlib import CycleError, TopologicalSorter

import numpy as np

from .adapters import Unit
from .errors import CosimError, SimulationError

ALGORITHMS = ("jacobi", "gauss-seidel")


@dataclass(frozen=True)
class Connection:
    """``src_unit.src_port -> dst_unit.dst_port`` (ports of equal size and unit)."""

    src_unit: str
    src_port: str
    dst_unit: str
    dst_port: str


@dataclass(frozen=True)
class LimitMonitor:
    """Watch ``unit.output`` (a margin: negative means violated) after every step.

    ``policy``: ``flag`` (record only), ``stop`` (end the run, status
    ``stopped``) or ``cut`` (set the fixed input ``cut_input`` of ``unit`` to 0
    from then on: the driver is switched off).
    """

    unit: str
    output: str
    policy: str
    cut_input: str = ""


LIMIT_POLICIES = ("flag", "stop", "cut")


@dataclass
class MasterSettings:
    algorithm: str = "gauss-seidel"
    step: float = 5e-4  # macro step [s]
    start_time: float = 0.0  # [s]
    stop_time: float = 1.0  # [s]
    order: tuple[str, ...] = ()
    blowup: float = 1e8  # largest |value| of any output or state accepted
    record_every: int = 1  # record every n-th macro step


@dataclass
class Result:
    time: np.ndarray
    outputs: dict[str, np.ndarray]  # "unit.port" -> (time, size)
    units: dict[str, str]  # "unit.port" -> unit string
    status: str
    message: str
    wall_time: float
    stats: dict[str, int] = field(default_factory=dict)
    events: dict[str, float] = field(default_factory=dict)


class Master:
    def __init__(
        self,
        units: list[Unit],
        connections: list[Connection],
        settings: MasterSettings,
        fixed_inputs: dict[tuple[str, str], np.ndarray] | None = None,
        monitors: list[LimitMonitor] | None = None,
    ) -> None:
        self.monitors = list(monitors or [])
        self.events: dict[str, float] = {}
        if settings.algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm '{settings.algorithm}' (expected {', '.join(ALGORITHMS)})")
        self.units = {u.name: u for u in units}
        self.settings = settings
        self.connections = connections
        # output store: one flat vector per unit
        self._y = {u.name: np.zeros(u.n_outputs) for u in units}
        self._u = {u.name: np.zeros(u.n_inputs) for u in units}
        self._sources: dict[str, list[tuple[slice, str, slice]]] = {u.name: [] for u in units}
        for c in connections:
            sp = self.units[c.src_unit].outputs_[c.src_port]
            dp = self.units[c.dst_unit].inputs[c.dst_port]
            self._sources[c.dst_unit].append((dp.slice, c.src_unit, sp.slice))
        for (unit, port), value in (fixed_inputs or {}).items():
            self._u[unit][self.units[unit].inputs[port].slice] = value
        self.stateful = [u for u in units if u.stateful and u.n_inputs + u.n_outputs > 0]
        if settings.order:
            rank = {name: k for k, name in enumerate(settings.order)}
            self.stateful.sort(key=lambda u: rank.get(u.name, len(rank)))
        algebraic = [u for u in units if u.feedthrough]
        graph = {
            u.name: {src for _, src, _ in self._sources[u.name] if self.units[src].feedthrough}
            for u in algebraic
        }
        try:
            self.algebraic = [self.units[n] for n in TopologicalSorter(graph).static_order()]
        except CycleError as exc:
            raise CosimError(f"algebraic loop between feedthrough units: {exc.args[1]}") from None

    def _gather(self, unit: Unit) -> np.ndarray:
        u = self._u[unit.name]
        for dst, src, sl in self._sources[unit.name]:
            u[dst] = self._y[src][sl]
        return u

    def _refresh_algebraic(self) -> None:
        for unit in self.algebraic:
            unit.set_inputs(self._gather(unit))
            self._y[unit.name] = unit.outputs()

    def _check(self, t: float) -> None:
        limit = self.settings.blowup
        for name, y in self._y.items():
            bad = ~np.isfinite(y) | (np.abs(y) > limit)
            if bad.any():
                k = int(np.argmax(bad))
                var = self.units[name].output_names()[k]
                what = "is not finite" if not np.isfinite(y[k]) else f"exceeds {limit:g} (blow-up)"
                raise SimulationError(name, var, t, f"output {what}: {y[k]}")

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
        return stop

    def run(self) -> Result:
        s = self.settings
        h = s.step
        n_steps = int(round((s.stop_time - s.start_time) / h))
        if n_steps < 1:
            raise CosimError(
                f"stop time {s.stop_time} s is not after start time {s.start_time} s by a macro step {h} s"
            )
        wall0 = _time.perf_counter()
        for unit in self.units.values():
            unit.initialize(s.start_time)
            if not unit.feedthrough:  # constants and state-only outputs
                unit.set_inputs(self._u[unit.name])
                self._y[unit.name] = unit.outputs()
        self._refresh_algebraic()
        for unit in self.stateful:
            unit.set_inputs(self._gather(unit))
            self._y[unit.name] = unit.outputs()
        self._refresh_algebraic()
        records_t = [s.start_time]
        records = [np.concatenate([self._y[n] for n in self.units])]
        status, message = "ok", ""
        done = 0
        try:
            self._check(s.start_time)
            for k in range(n_steps):
                t = s.start_time + k * h
                t_next = s.start_time + (k + 1) * h
                if s.algorithm == "jacobi":
                    for unit in self.stateful:
                        unit.set_inputs(self._gather(unit))
                    for unit in self.stateful:
                        unit.step(t, h)
                    for unit in self.stateful:
                        self._y[unit.name] = unit.outputs()
                    self._refresh_algebraic()
                else:
                    for unit in self.stateful:
                        self._refresh_algebraic()
                        unit.set_inputs(self._gather(unit))
                        unit.step(t, h)
                        self._y[unit.name] = unit.outputs()
                    self._refresh_algebraic()
                # inputs that feed the next step's derivatives also define outputs at t_next
                for unit in self.stateful:
                    if unit.feedthrough:
                        unit.set_inputs(self._gather(unit))
                        self._y[unit.name] = unit.outputs()
                self._check(t_next)
                done = k + 1
                if self.monitors and self._watch(t_next):
                    records_t.append(t_next)
                    records.append(np.concatenate([self._y[n] for n in self.units]))
                    status = "stopped"
                    message = "; ".join(f"{k_} at t = {v:.6g} s" for k_, v in self.events.items())
                    break
                if (k + 1) % s.record_every == 0 or k + 1 == n_steps:
                    records_t.append(t_next)
                    records.append(np.concatenate([self._y[n] for n in self.units]))
        except SimulationError as exc:
            status, message = "failed", str(exc)  # the samples up to the last good step are kept
        if self.events and status == "ok":
            message = "; ".join(f"{k_} at t = {v:.6g} s" for k_, v in self.events.items())
        wall = _time.perf_counter() - wall0
        data = np.array(records)
        outputs: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        col = 0
        for name, unit in self.units.items():
            for port in unit.outputs_.values():
                outputs[f"{name}.{port.name}"] = data[:, col + port.offset : col + port.offset + port.size]
                units[f"{name}.{port.name}"] = port.unit
            col += unit.n_outputs
        stats = {
            "macro_steps": done,
            "rejected_steps": 0,
            # right-hand sides of the integrated units, Jacobian difference quotients included
            "rhs_evaluations": sum(u.stats.rhs_evaluations for u in self.units.values() if u.stateful),
            "algebraic_evaluations": sum(
                u.stats.rhs_evaluations for u in self.units.values() if not u.stateful
            ),
            "integrator_steps": sum(u.stats.integrator_steps for u in self.units.values()),
        }
        result = Result(np.array(records_t), outputs, units, status, message, wall, stats)
        result.events = dict(self.events)
        return result

    def close(self) -> None:
        for unit in self.units.values():
            unit.close()
