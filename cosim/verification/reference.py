"""The monolithic reference: every model-exchange unit and the algebraic network as one stiff ODE.

Co-simulation error is measured against this (docs/numerics.md, "Monolithic reference").
There is no macro step and no coupling error: the states of all
model-exchange units form one vector ``X``; its right-hand side sets every
unit's states, reads their outputs, evaluates the algebraic units (the
magnetic block) and the connections, sets the inputs and gathers the state
derivatives.  Two implementations of the same equations:

* :func:`monolithic_fmu`: the **same FMUs** as the co-simulation, integrated
  by one SUNDIALS CVODE (BDF, dense difference-quotient Jacobian, FMPy's
  build) over the whole run, with output on the grid by CVODE's own
  interpolation (no restarts);
* :func:`monolithic_casadi`: the CasADi blocks the FMUs were exported from
  (``Assembly.blocks``) and the magnetic function, one symbolic ODE
  integrated by CasADi's ``cvodes`` with exact AD Jacobians.

Both use ``abstol = rtol`` (FMPy: ``rtol × nominal``, the nominals of our
FMUs are 1).  Limitations: model-exchange units only (a co-simulation FMU
has no right-hand side), no output of a model-exchange unit may depend on a
connected input (no algebraic loop through an FMU), and limit monitors
(``cut``/``stop``) are not applied.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from cosim.errors import CosimError, SimulationError
from cosim.master import Connection, Master, MasterSettings, monolithic
from cosim.units import CasadiUnit, ConstantUnit, Unit


@dataclass
class Reference:
    """Outputs of every unit on ``time`` (as :attr:`cosim.master.master.Result.outputs`)."""

    time: np.ndarray
    outputs: dict[str, np.ndarray]
    units: dict[str, str]
    method: str
    rtol: float
    wall_time: float
    stats: dict[str, Any] = field(default_factory=dict)


def _network_master(
    units: list[Unit], connections: list[Connection], fixed: dict[tuple[str, str], np.ndarray], t0: float
) -> Master:
    master = Master(units, connections, MasterSettings(step=1.0, start_time=t0, stop_time=t0 + 1.0), fixed)
    reason = monolithic.obstacle(master)
    if reason:
        raise CosimError(f"the monolithic reference cannot run: {reason}")
    return master


def monolithic_fmu(
    units: list[Unit],
    connections: list[Connection],
    fixed: dict[tuple[str, str], np.ndarray],
    grid: np.ndarray,
    rtol: float = 1e-10,
    max_steps: int = 1_000_000,
) -> Reference:
    """Integrate the FMUs of ``units`` as one system with CVODE; outputs on ``grid`` [s].

    The system is the master's monolithic algorithm (:class:`cosim.master.monolithic.System`)
    at ``rtol``, without limit monitors, on an arbitrary grid."""
    grid = np.asarray(grid, dtype=float)
    t0 = float(grid[0])
    master = _network_master(units, connections, fixed, t0)
    wall0 = _time.perf_counter()
    master.start()  # instantiate, initial outputs and consistent inputs
    system = monolithic.System(master, t0, rtol, max_steps)
    records = [master.record()]
    try:
        system.set_time(t0)
        system.evaluate()
        for k in range(1, len(grid)):
            system.step(float(grid[k - 1]), float(grid[k]))
            system.network()
            records.append(master.record())
        stats = system.stats()
    finally:
        wall = _time.perf_counter() - wall0
        for u in system.me:
            u.close()
    outputs, unit_names = master.split_records(np.array(records))
    return Reference(grid.copy(), outputs, unit_names, "fmu", rtol, wall, stats)


def monolithic_casadi(
    units: list[Unit],
    connections: list[Connection],
    fixed: dict[tuple[str, str], np.ndarray],
    blocks: dict[str, Any],
    grid: np.ndarray,
    rtol: float = 1e-10,
) -> Reference:
    """The same system from the CasADi blocks (``blocks[name]``: the Block of FMU unit ``name``
    with the unit's parameter values ``p0`` and initial states ``x0``), integrated by ``cvodes``."""
    grid = np.asarray(grid, dtype=float)
    master = _network_master(units, connections, fixed, float(grid[0]))
    me = master.stateful
    X, xs = _block_states(me, blocks)
    xdots, outs = _symbolic_network(master, blocks, xs)
    x0 = np.concatenate([np.asarray(blocks[u.name].x0, dtype=float) for u in me])
    integ = ca.integrator(
        "monolithic",
        "cvodes",
        {"x": X, "ode": ca.vertcat(*xdots)},
        float(grid[0]),
        grid[1:].tolist(),
        {"reltol": rtol, "abstol": rtol, "max_num_steps": 1_000_000},
    )
    post = ca.Function("post", [X], [ca.vertcat(*[outs[name] for name in master.units])])
    wall0 = _time.perf_counter()
    try:
        xf = integ(x0=x0)["xf"].full()
    except RuntimeError as exc:
        raise SimulationError("<monolithic>", "<states>", float(grid[0]), f"cvodes failed: {exc}") from None
    ys = post.map(xf.shape[1] + 1)(np.column_stack([x0, xf])).full().T
    wall = _time.perf_counter() - wall0
    st = integ.stats()
    outputs, unit_names = master.split_records(ys)
    return Reference(
        grid.copy(),
        outputs,
        unit_names,
        "casadi",
        rtol,
        wall,
        {"rhs_evaluations": int(st.get("nfevals", 0)), "integrator_steps": int(st.get("nsteps", 0))},
    )


def _block_states(me: list[Unit], blocks: dict[str, Any]) -> tuple[ca.MX, dict[str, ca.MX]]:
    """The symbolic state vector ``X`` of the blocks of ``me`` and each unit's slice of it."""
    for u in me:
        if u.name not in blocks:
            raise CosimError(f"no CasADi block for unit '{u.name}'")
    nxs = [len(blocks[u.name].states) for u in me]
    X = ca.MX.sym("X", int(sum(nxs)))
    xs: dict[str, ca.MX] = {}
    off = 0
    for u, nx in zip(me, nxs, strict=True):
        xs[u.name] = X[off : off + nx]
        off += nx
    return X, xs


def _flat_inputs(master: Master, unit: Unit, out: dict[str, ca.MX]) -> list[Any]:
    """The input elements of ``unit``: the fixed inputs, replaced by the connected outputs in ``out``."""
    elems: list[Any] = [float(v) for v in master.inputs_of(unit.name)]  # fixed inputs, 0 elsewhere
    for dst, src, sl in master.input_sources(unit.name):
        src_idx = np.arange(master.units[src].n_outputs)[sl]
        for d, s in zip(np.arange(unit.n_inputs)[dst], src_idx, strict=True):
            elems[int(d)] = out[src][int(s)]
    return elems


def _block_call(
    blocks: dict[str, Any], xs: dict[str, ca.MX], u: Unit, u_elems: list[Any]
) -> tuple[ca.MX, ca.MX]:
    """The state derivatives and the unit-ordered outputs of the block of ``u`` at inputs ``u_elems``."""
    b = blocks[u.name]
    in_names = [n for p in u.inputs.values() for n in p.names]
    order = [in_names.index(n) for n in b.names("inputs")]
    ub = ca.vertcat(*[u_elems[k] for k in order]) if order else ca.MX(0, 1)
    xdot, y = b.function(xs[u.name], ub, ca.DM(b.p0))
    out_names = b.names("outputs")
    y_unit = ca.vertcat(*[y[out_names.index(n)] for n in u.output_names()])
    return xdot, y_unit


def _symbolic_network(
    master: Master, blocks: dict[str, Any], xs: dict[str, ca.MX]
) -> tuple[list[ca.MX], dict[str, ca.MX]]:
    """The symbolic state derivatives of the blocks and the outputs of every unit of ``master``."""
    me = master.stateful
    outs: dict[str, ca.MX] = {}
    for name, unit in master.units.items():
        if isinstance(unit, ConstantUnit):
            outs[name] = ca.MX(ca.DM(unit.outputs()))
    for u in me:  # first pass: outputs with the fixed inputs only (outputs see no connected input)
        outs[u.name] = _block_call(blocks, xs, u, [float(v) for v in master.inputs_of(u.name)])[1]
    for a in master.algebraic:
        if not isinstance(a, CasadiUnit):
            raise CosimError(f"the CasADi reference needs CasADi algebraic units; '{a.name}' is not")
        outs[a.name] = a.function(ca.vertcat(*_flat_inputs(master, a, outs)))
    algebraic = [a for a in master.algebraic if isinstance(a, CasadiUnit)]
    xdots = []
    for u in me:
        xdot, y = _block_call(blocks, xs, u, _flat_inputs(master, u, outs))
        xdots.append(xdot)
        outs[u.name] = y
    for a in algebraic:  # outputs on the grid with the final unit outputs
        outs[a.name] = a.function(ca.vertcat(*_flat_inputs(master, a, outs)))
    return xdots, outs


def from_assembly(assembly: Any, grid: np.ndarray, rtol: float = 1e-10, method: str = "fmu") -> Reference:
    """The monolithic reference of a scene's :class:`~cosim.assembly.builder.Assembly` on ``grid``."""
    if method == "fmu":
        return monolithic_fmu(assembly.units, assembly.connections, assembly.fixed_inputs, grid, rtol)
    if method == "casadi":
        return monolithic_casadi(
            assembly.units, assembly.connections, assembly.fixed_inputs, assembly.blocks, grid, rtol
        )
    raise CosimError(f"unknown reference method '{method}' (expected fmu or casadi)")


__all__ = ["Reference", "from_assembly", "monolithic_casadi", "monolithic_fmu"]
