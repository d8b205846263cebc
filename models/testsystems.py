"""Small linear test systems with known analytic solutions (for the co-simulation numerics).

The **split oscillator**: two scalar first-order units, each a
:func:`first_order` block ``x' = a x + b u, y = c x``, coupled ``y_A -> u_B``
and ``y_B -> u_A``::

    unit A:  x1' = -λ x1 + ω u_A,   u_A = x2
    unit B:  x2' = -λ x2 - ω u_B,   u_B = x1

Together ``x' = M x`` with ``M = [[-λ, ω], [-ω, -λ]]`` (eigenvalues -λ ± iω), so

    x1(t) = e^{-λt} ( x1(0) cos ωt + x2(0) sin ωt )
    x2(t) = e^{-λt} ( x2(0) cos ωt - x1(0) sin ωt )

(:func:`oscillator_solution`).  Each unit alone is smooth and linear, so the
only error of a co-simulation with accurate unit integrators is the coupling
error: zero-order hold gives global order 1, input extrapolation of order k
gives order k + 1.

:func:`cs_slave_source` returns the Python source of the same first-order
unit as a co-simulation FMU for ``pythonfmu`` (FMI 2.0) or ``pythonfmu3``
(FMI 3.0): its ``do_step`` advances the exact solution for the input held
over the step.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .block import Block, Var

FIRST_ORDER_PARAMS = (
    Var("a", "1/s", "state coefficient"),
    Var("b", "1/s", "input coefficient"),
    Var("c", "1", "output coefficient"),
)


def first_order(a: float = -1.0, b: float = 1.0, c: float = 1.0, x0: float = 0.0) -> Block:
    """The block ``x' = a x + b u``, ``y = c x`` (dimensionless x, u, y; time in s)."""
    x = ca.SX.sym("x", 1)
    u = ca.SX.sym("u", 1)
    p = ca.SX.sym("p", 3)
    xdot = p[0] * x + p[1] * u
    y = p[2] * x
    f = ca.Function("first_order", [x, u, p], [xdot, y], ["x", "u", "p"], ["xdot", "y"])
    return Block(
        name="first_order",
        states=(Var("x", "1", "state"),),
        inputs=(Var("u", "1", "input"),),
        params=FIRST_ORDER_PARAMS,
        outputs=(Var("y", "1", "output"),),
        function=f,
        x0=(float(x0),),
        p0=(float(a), float(b), float(c)),
    )


def oscillator_parameters(lam: float, omega: float) -> tuple[dict[str, float], dict[str, float]]:
    """FMU parameters ``{a, b, c}`` of units A and B of the split oscillator."""
    return {"a": -lam, "b": omega, "c": 1.0}, {"a": -lam, "b": -omega, "c": 1.0}


def oscillator_solution(t: np.ndarray, lam: float, omega: float, x10: float, x20: float) -> np.ndarray:
    """Exact ``(x1(t), x2(t))`` of the split oscillator, shape ``(len(t), 2)``."""
    t = np.asarray(t, dtype=float)
    e = np.exp(-lam * t)
    c, s = np.cos(omega * t), np.sin(omega * t)
    return np.stack([e * (x10 * c + x20 * s), e * (x20 * c - x10 * s)], axis=-1)


_CS_FMI2 = '''\
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    """x' = a x + b u, y = c x; exact step for the input held over the step."""

    author = "cosim tests"
    description = "first-order linear unit (co-simulation, FMI 2.0)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a, self.b, self.c = -1.0, 1.0, 1.0
        self.x0 = 0.0
        self.x = 0.0
        self.u = 0.0
        self.y = 0.0
        tunable = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        for name in ("a", "b", "c", "x0"):
            self.register_variable(Real(name, **tunable))
        self.register_variable(Real("x", causality=Fmi2Causality.local))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x0
        self.y = self.c * self.x

    def do_step(self, current_time, step_size):
        if self.a == 0.0:
            self.x += step_size * self.b * self.u
        else:
            e = math.exp(self.a * step_size)
            self.x = e * self.x + (e - 1.0) / self.a * self.b * self.u
        self.y = self.c * self.x
        return True
'''

_CS_FMI3 = '''\
import math

from pythonfmu3 import Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64


class {name}(Fmi3Slave):
    """x' = a x + b u, y = c x; exact step for the input held over the step."""

    author = "cosim tests"
    description = "first-order linear unit (co-simulation, FMI 3.0)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.a, self.b, self.c = -1.0, 1.0, 1.0
        self.x0 = 0.0
        self.x = 0.0
        self.u = 0.0
        self.y = 0.0
        self.time = 0.0
        self.register_variable(
            Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous)
        )
        tunable = dict(causality=Fmi3Causality.parameter, variability=Fmi3Variability.tunable)
        for name in ("a", "b", "c", "x0"):
            self.register_variable(Float64(name, **tunable))
        self.register_variable(Float64("x", causality=Fmi3Causality.local))
        self.register_variable(Float64("u", causality=Fmi3Causality.input))
        self.register_variable(Float64("y", causality=Fmi3Causality.output))

    def exit_initialization_mode(self):
        self.x = self.x0
        self.y = self.c * self.x

    def do_step(self, current_time, step_size):
        if self.a == 0.0:
            self.x += step_size * self.b * self.u
        else:
            e = math.exp(self.a * step_size)
            self.x = e * self.x + (e - 1.0) / self.a * self.b * self.u
        self.y = self.c * self.x
        self.time = current_time + step_size
        return True
'''


def cs_slave_source(fmi_version: str, name: str = "first_order_cs") -> str:
    """Source of a ``pythonfmu`` (``"2.0"``) or ``pythonfmu3`` (``"3.0"``) slave of :func:`first_order`."""
    if fmi_version == "2.0":
        return _CS_FMI2.format(name=name)
    if fmi_version == "3.0":
        return _CS_FMI3.format(name=name)
    raise ValueError(f"FMI version '{fmi_version}' (expected 2.0 or 3.0)")
