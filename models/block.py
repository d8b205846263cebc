"""A physical block as data: its variables (with units) and one CasADi function.

Every dynamic block of :mod:`cosim_models` is described by a :class:`Block`:
the ordered states, inputs, parameters and outputs, each a :class:`Var` with
its SI unit, and a single ``casadi.Function`` ``f(x, u, p) -> (xdot, y)``.
The same function is exported to the FMU (:func:`build_dae`), integrated by
CasADi directly (benchmarks, reference solutions) and used inside the
optimal-control problem, so the equations exist exactly once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca


@dataclass(frozen=True)
class Var:
    """A scalar model variable: ``name``, SI ``unit`` ("1" if dimensionless), text.

    For parameters, ``check`` is the physical range a value must lie in (``"positive"``,
    ``"nonnegative"`` or ``""``: any finite value), and ``scene`` marks a parameter the scene
    sets at instantiation (placement, gravity, a mounted load) rather than a parameter file.
    These declarations are the parameter files' schema (:func:`cosim.parts.base.parameter_schema`),
    so a parameter's name and unit are written once, here.
    """

    name: str
    unit: str
    description: str = ""
    check: str = ""
    scene: bool = False


@dataclass(frozen=True)
class Block:
    """A dynamic block ``xdot, y = f(x, u, p)``.

    ``x0`` are default initial states, ``p0`` parameter values (SI) that become
    the FMU's parameter start values.
    """

    name: str
    states: tuple[Var, ...]
    inputs: tuple[Var, ...]
    params: tuple[Var, ...]
    outputs: tuple[Var, ...]
    function: ca.Function
    x0: tuple[float, ...]
    p0: tuple[float, ...]
    options: dict[str, object] = field(default_factory=dict)

    def names(self, kind: str) -> list[str]:
        return [var.name for var in getattr(self, kind)]


def build_dae(block: Block) -> ca.DaeBuilder:
    """The :class:`casadi.DaeBuilder` of ``block``, ready for ``export_fmu``.

    States are FMU variables of causality ``local`` whose derivatives the ODE
    defines (initial ``exact``, start from ``block.x0``); the outputs are
    ``output`` variables defined by the block function; parameters are
    ``tunable`` with the block's values as start.
    """
    dae = ca.DaeBuilder(block.name)
    xs = []
    for var, start in zip(block.states, block.x0, strict=True):
        xs.append(
            dae.add(
                var.name,
                "local",
                dict(unit=var.unit, description=var.description, start=start, initial="exact"),
            )
        )
    us = [
        dae.add(var.name, "input", dict(unit=var.unit, description=var.description, start=0.0))
        for var in block.inputs
    ]
    ps = [
        dae.add(var.name, "parameter", "tunable", dict(unit=var.unit, description=var.description, start=val))
        for var, val in zip(block.params, block.p0, strict=True)
    ]
    xdot, y = block.function(ca.vertcat(*xs), ca.vertcat(*us), ca.vertcat(*ps))
    dae.eq(dae.der(ca.vertcat(*xs)), xdot)
    for k, var in enumerate(block.outputs):
        out = dae.add(var.name, "output", dict(unit=var.unit, description=var.description))
        dae.eq(out, y[k])
    return dae
