"""The unit protocol: everything the master steps speaks it.

A unit has named vector *ports* (inputs and outputs, each with a size and an
SI unit) and implements :class:`Unit`::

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
    close()                   release resources

Implementations: :class:`~cosim.units.fmu_me.FmuModelExchangeUnit` (model-exchange FMUs),
:class:`~cosim.units.fmu_cs.FmuCoSimulationUnit` (co-simulation FMUs),
:class:`~cosim.units.fmu_me_events.FmuEventUnit` (any model-exchange FMU, with events),
:class:`~cosim.units.native.CasadiUnit` and :class:`~cosim.units.native.ConstantUnit`, the
magnetic blocks (:mod:`cosim.units.magnetics`, :mod:`cosim.units.finite`) and the schedule
replay (:mod:`cosim.schedule.replay`).
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.core.algorithms import InputPolynomial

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


class Unit(ABC):
    """A co-simulation unit: what the master steps (the module docstring lists the protocol).

    Subclasses set ``inputs`` and ``outputs_`` (ports by name, in vector order) and implement
    the abstract methods; ``feedthrough`` says whether an output depends directly on an input
    (an algebraic unit has ``stateful = False``)."""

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
        """The number of scalar inputs."""
        return sum(p.size for p in self.inputs.values())

    @property
    def n_outputs(self) -> int:
        """The number of scalar outputs."""
        return sum(p.size for p in self.outputs_.values())

    def output_names(self) -> list[str]:
        """The scalar output names in vector order."""
        return [n for p in self.outputs_.values() for n in p.names]

    @abstractmethod
    def initialize(self, t0: float) -> None:
        """Set up at the start time ``t0`` [s] (instantiate, initial states); may be called again."""

    @abstractmethod
    def set_inputs(self, u: np.ndarray) -> None:
        """Set the whole input vector ``u`` (port order, SI), held constant over the next step."""

    @abstractmethod
    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h`` [s] with the inputs (or input polynomial) last set;
        raise :class:`~cosim.errors.SimulationError` on failure."""

    @abstractmethod
    def outputs(self) -> np.ndarray:
        """The whole output vector at the current time (port order, SI; a copy)."""

    @abstractmethod
    def save_state(self) -> Any:
        """An exact snapshot of the unit (states and inputs) for rollback."""

    @abstractmethod
    def restore_state(self, state: Any) -> None:
        """Return to the snapshot ``state`` bit for bit (it stays valid for another restore)."""

    def discard_state(self, state: Any) -> None:  # noqa: B027 - optional hook, nothing to free by default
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

    def close(self) -> None:  # noqa: B027 - optional hook, nothing to release by default
        """Release the unit's resources (FMU instance, temporary files); idempotent."""


def direct_feedthrough(md: Any, inputs: dict[str, Port]) -> set[str]:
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


__all__ = ["Port", "Unit", "UnitStats", "direct_feedthrough", "group_ports", "ports_from"]
