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

import ctypes
import time as _time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv

from cosim.errors import CosimError, SimulationError
from cosim.master import Connection, Master, MasterSettings
from cosim.units import CasadiUnit, ConstantUnit, FmuModelExchangeUnit, Unit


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
    for unit in master.stateful:
        if not isinstance(unit, FmuModelExchangeUnit):
            raise CosimError(
                f"the monolithic reference needs model-exchange units; '{unit.name}' is {type(unit).__name__}"
            )
        connected = {n for dst, _, _ in master.input_sources(unit.name) for n in _names(unit, dst)}
        for o in unit.md.outputs:
            deps = {d.name for d in o.dependencies} if o.dependencies is not None else connected
            if deps & connected:
                raise CosimError(
                    f"the monolithic reference cannot solve the algebraic loop through "
                    f"'{unit.name}.{o.variable.name}' (it depends on a connected input)"
                )
    return master


def _names(unit: Unit, sl: slice) -> list[str]:
    flat = [n for p in unit.inputs.values() for n in p.names]
    return flat[sl]


def _offset(ptr: Any, k: int) -> Any:
    return ctypes.cast(ctypes.addressof(ptr.contents) + 8 * k, ctypes.POINTER(ctypes.c_double))


def monolithic_fmu(
    units: list[Unit],
    connections: list[Connection],
    fixed: dict[tuple[str, str], np.ndarray],
    grid: np.ndarray,
    rtol: float = 1e-10,
    max_steps: int = 1_000_000,
) -> Reference:
    """Integrate the FMUs of ``units`` as one system with CVODE; outputs on ``grid`` [s]."""
    grid = np.asarray(grid, dtype=float)
    t0 = float(grid[0])
    master = _network_master(units, connections, fixed, t0)
    wall0 = _time.perf_counter()
    master.start()  # instantiate, initial outputs and consistent inputs
    me, offsets = _model_exchange_units(master)
    solver = _cvode_solver(master, me, offsets, t0, rtol, max_steps)
    records = [master.record()]
    try:
        _step_on_grid(solver, master, me, grid, records)
        stats = _cvode_stats(solver)
    finally:
        wall = _time.perf_counter() - wall0
        for u in me:
            u.close()
    outputs, unit_names = master.split_records(np.array(records))
    return Reference(
        grid.copy(),
        outputs,
        unit_names,
        "fmu",
        rtol,
        wall,
        {
            "rhs_evaluations": stats["CVodeGetNumRhsEvals"] + stats["CVodeGetNumLinRhsEvals"],
            "jacobian_rhs_evaluations": stats["CVodeGetNumLinRhsEvals"],
            "integrator_steps": stats["CVodeGetNumSteps"],
        },
    )


def _model_exchange_units(master: Master) -> tuple[list[FmuModelExchangeUnit], list[int]]:
    """The started model-exchange units of ``master`` and the offsets of their states in ``X``."""
    me: list[FmuModelExchangeUnit] = [u for u in master.stateful if isinstance(u, FmuModelExchangeUnit)]
    offsets = np.cumsum([0] + [u.nx for u in me]).tolist()
    fmus = [u.fmu for u in me]
    if any(f is None for f in fmus):  # pragma: no cover - initialised above
        raise CosimError("FMU not instantiated")
    return me, offsets


def _set_time(me: list[FmuModelExchangeUnit], t: float) -> None:
    """Set the time ``t`` of every FMU in ``me``."""
    for u in me:
        u.fmu.setTime(t)  # type: ignore[union-attr]


def _evaluate(master: Master, me: list[FmuModelExchangeUnit]) -> None:
    """Read the outputs of ``me``, evaluate the network and write the inputs of ``me``."""
    for u in me:
        master.outputs_of(u.name)[:] = u.outputs()
    master.network()
    for u in me:
        u.write_inputs(master.inputs_of(u.name))


class _NoInput:
    """FMPy's solver input: none (the network sets the inputs in the right-hand side)."""

    def apply(self, t: float) -> None:
        """Nothing to apply."""


def _cvode_solver(
    master: Master,
    me: list[FmuModelExchangeUnit],
    offsets: list[int],
    t0: float,
    rtol: float,
    max_steps: int,
) -> CVodeSolver:
    """FMPy's CVODE over the states of ``me`` at ``offsets``, the network evaluated in the right-hand side."""
    n = int(offsets[-1])

    def each(ptr: Any, call: str) -> None:
        for u, off in zip(me, offsets, strict=False):
            getattr(u.fmu, call)(_offset(ptr, off), u.nx)

    def get_x(px: Any, _n: int) -> None:
        each(px, "getContinuousStates")

    def set_x(px: Any, _n: int) -> None:
        each(px, "setContinuousStates")

    def get_nominals(px: Any, _n: int) -> None:
        each(px, "getNominalsOfContinuousStates")

    def set_time(t: float) -> None:
        _set_time(me, t)

    def get_dx(pdx: Any, _n: int) -> None:
        _evaluate(master, me)
        each(pdx, "getContinuousStateDerivatives")

    return CVodeSolver(
        nx=n,
        nz=0,
        get_x=get_x,
        set_x=set_x,
        get_dx=get_dx,
        get_z=lambda z, nz: None,
        get_nominals=get_nominals,
        set_time=set_time,
        input=_NoInput(),
        startTime=t0,
        relativeTolerance=rtol,
        maxNumSteps=max_steps,
    )


def _step_on_grid(
    solver: CVodeSolver,
    master: Master,
    me: list[FmuModelExchangeUnit],
    grid: np.ndarray,
    records: list[np.ndarray],
) -> None:
    """Step ``solver`` from grid point to grid point, appending the network outputs to ``records``."""
    for k in range(1, len(grid)):
        try:
            solver.step(float(grid[k - 1]), float(grid[k]))
        except RuntimeError as exc:
            raise SimulationError("<monolithic>", "<states>", float(grid[k - 1]), str(exc)) from None
        _set_time(me, float(grid[k]))
        _evaluate(master, me)
        records.append(master.record())


def _cvode_stats(solver: CVodeSolver) -> dict[str, int]:
    """CVODE's right-hand-side evaluation and step counters of ``solver``."""
    stats = {name: _counter(solver, name) for name in ("CVodeGetNumRhsEvals", "CVodeGetNumLinRhsEvals")}
    stats["CVodeGetNumSteps"] = _counter(solver, "CVodeGetNumSteps")
    return stats


def _counter(solver: CVodeSolver, name: str) -> int:
    fn = getattr(_cv.sundials_cvode, name)
    fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]
    fn.restype = ctypes.c_int
    v = ctypes.c_long()
    fn(solver.cvode_mem, ctypes.byref(v))
    return int(v.value)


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
