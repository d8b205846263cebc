"""Native units: algebraic CasADi functions and constants.

* :class:`CasadiUnit`: a native block given as a CasADi function (the
  magnetic interaction), algebraic: outputs are a function of the inputs.
* :class:`ConstantUnit`: fixed outputs (a permanent magnet on a fixed handle).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from cosim.units.protocol import Port, Unit, UnitStats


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


__all__ = ["CasadiUnit", "ConstantUnit"]
