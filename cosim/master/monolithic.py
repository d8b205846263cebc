"""The monolithic algorithm: every model-exchange FMU and the algebraic network as one CVODE system.

There is no macro step and no coupling error (docs/numerics.md, "Monolithic
algorithm").  The continuous states of all model-exchange units form one
vector ``X``; its right-hand side sets every unit's states and time, reads
their outputs, evaluates the algebraic units (the magnetic block) and the
connections (:meth:`Master.network <cosim.master.master.Master.network>`),
writes the inputs and gathers the state derivatives.  One SUNDIALS CVODE (BDF,
dense difference-quotient Jacobian, FMPy's build) integrates ``X`` over the
whole run with its own step-size and order control; the outputs on the grid
``t0 + k·step`` come from CVODE's interpolation (no restart at the grid
points).  The master's checks (NaN, blow-up), limit monitors and records are
applied at every grid point; a ``cut`` monitor is a discontinuity of an input,
after which CVODE is restarted at that grid point.

It needs every stateful unit to be a model-exchange FMU integrated by CVODE
and no output of such a unit to depend on a connected input (no algebraic loop
through an FMU): :func:`obstacle` says why a set of units cannot run
monolithically, and ``algorithm = "auto"`` chooses this algorithm exactly when
there is none (:func:`resolve`).  The same system at a tight tolerance is the
monolithic reference of :mod:`cosim.verification.reference`.
"""

from __future__ import annotations

import ctypes
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from fmpy.sundials import CVodeSolver
from fmpy.sundials import cvode as _cv
from fmpy.sundials.libraries import sundials_nvecserial as _nvec
from fmpy.sundials.sundials_nvector import N_Vector

from cosim.errors import CosimError, SimulationError
from cosim.units import FmuModelExchangeUnit, Unit, fast_cvode

if TYPE_CHECKING:
    from cosim.master.master import Master
    from cosim.master.settings import Connection, MasterSettings

for _fn in ("CVodeGetNumRhsEvals", "CVodeGetNumSteps", "CVodeGetNumLinRhsEvals"):
    getattr(_cv.sundials_cvode, _fn).argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_long)]
    getattr(_cv.sundials_cvode, _fn).restype = ctypes.c_int
_NV_ADDR = _nvec["N_VGetArrayPointer_Serial"]  # a function object of our own: the data address as an int
_NV_ADDR.argtypes = [N_Vector]
_NV_ADDR.restype = ctypes.c_void_p
# fmi3{Get,Set}ContinuousStates / fmi3GetContinuousStateDerivatives(instance, double*, size_t), the
# pointer passed as an address (FMPy declares it a POINTER(c_double), which needs a cast per call)
_STATES_FN = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t)
# fmi3{Get,Set}Float64(instance, const uint32* vrs, size_t nvr, double* values, size_t nvalues)
_FLOAT64_FN = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_size_t
)

FALLBACK = "gauss-seidel"
"""What ``algorithm = "auto"`` runs when a unit needs co-simulation."""
MAX_STEPS = 20000
"""CVODE steps per output interval at most (as a model-exchange unit's per macro step): a run whose
step size collapses (a contact it cannot resolve) fails within seconds instead of grinding on."""


def _flat_input_names(unit: Unit, sl: slice) -> list[str]:
    return [n for p in unit.inputs.values() for n in p.names][sl]


def obstacle(master: Master) -> str:
    """Why the units of ``master`` cannot be integrated as one system ("" when they can)."""
    for unit in master.stateful:
        if not isinstance(unit, FmuModelExchangeUnit):
            return f"unit '{unit.name}' is a {type(unit).__name__}, not a model-exchange FMU"
        connected = {n for dst, _, _ in master.input_sources(unit.name) for n in _flat_input_names(unit, dst)}
        for o in unit.md.outputs:
            deps = {d.name for d in o.dependencies} if o.dependencies is not None else connected
            if deps & connected:
                return (
                    f"output '{unit.name}.{o.variable.name}' depends on a connected input "
                    "(an algebraic loop through an FMU)"
                )
    return ""


def chooses_monolithic(master: Master) -> bool:
    """What ``algorithm = "auto"`` decides for the units of ``master``: monolithic when the macro step
    is not adaptive, no unit needs co-simulation (:func:`obstacle`) and every unit asks for CVODE."""
    if master.settings.adaptive or obstacle(master):
        return False
    return all(getattr(u, "integrator", "") == "cvode" for u in master.stateful)


def resolve(
    settings: MasterSettings,
    units: list[Unit],
    connections: list[Connection],
    fixed_inputs: dict[tuple[str, str], np.ndarray] | None = None,
) -> str:
    """The algorithm ``settings.algorithm`` stands for: ``auto`` becomes ``monolithic`` when no unit
    needs co-simulation (:func:`obstacle`), else ``gauss-seidel``; any other name is itself."""
    if settings.algorithm != "auto":
        return settings.algorithm
    from cosim.master.master import Master
    from cosim.master.settings import MasterSettings

    probe = Master(
        units, connections, MasterSettings(algorithm=FALLBACK, adaptive=settings.adaptive), fixed_inputs
    )
    return "monolithic" if chooses_monolithic(probe) else FALLBACK


class _NoInput:
    """FMPy's solver input: none (the network sets the inputs in the right-hand side)."""

    def apply(self, t: float) -> None:
        """Nothing to apply."""


def components(master: Master) -> list[list[FmuModelExchangeUnit]]:
    """The model-exchange units of ``master`` in groups that do not interact: a unit joins the group
    of every stateful unit its inputs depend on, directly or through algebraic units.  Each group
    is its own CVODE system (one dense Jacobian over independent fingers would cost N² right-hand
    sides and its factorisation N³)."""
    me = [u for u in master.stateful if isinstance(u, FmuModelExchangeUnit)]
    root = {u.name: u.name for u in me}

    def find(n: str) -> str:
        while root[n] != n:
            root[n] = root[root[n]]
            n = root[n]
        return n

    for u in me:
        srcs = {src for _, src, _ in master.input_sources(u.name)}
        for a in master._upstream[u.name]:
            srcs |= {src for _, src, _ in master.input_sources(a.name)}
        for src in srcs & set(root):
            root[find(src)] = find(u.name)
    groups: dict[str, list[FmuModelExchangeUnit]] = {}
    for u in me:
        groups.setdefault(find(u.name), []).append(u)
    return list(groups.values())


class _Algebraic:
    """An algebraic unit evaluated into the master's arrays: a CasADi function through its buffer
    (pre-bound memory: ~30× cheaper than a call from Python, the same numbers), any other unit
    through ``set_inputs`` and ``outputs``."""

    def __init__(self, master: Master, unit: Unit) -> None:
        self.master, self.unit = master, unit
        self.evaluations = 0
        fn = getattr(unit, "function", None)
        self._trigger: Any = None
        if not isinstance(fn, ca.Function) or fn.n_in() != 1 or fn.n_out() != 1:
            return
        if fn.nnz_in(0) == unit.n_inputs and fn.nnz_out(0) == unit.n_outputs:  # dense in and out
            self._in = np.zeros(unit.n_inputs)
            self._out = np.zeros(unit.n_outputs)
            self._buf, self._trigger = fn.buffer()
            # the Python binding takes the buffer alone (the stubs ask for its size too)
            self._buf.set_arg(0, memoryview(self._in))  # type: ignore[call-arg, arg-type]
            self._buf.set_res(0, memoryview(self._out))  # type: ignore[call-arg, arg-type]

    def __call__(self) -> None:
        m, unit = self.master, self.unit
        self.evaluations += 1
        if self._trigger is None:
            unit.set_inputs(m._gather(unit))
            m.outputs_of(unit.name)[:] = unit.outputs()
            return
        self._in[:] = m._gather(unit)
        self._trigger()
        m.outputs_of(unit.name)[:] = self._out


class Network:
    """The master's network ``G(Y)`` (:meth:`Master.network <cosim.master.master.Master.network>`) with
    the algebraic units evaluated by :class:`_Algebraic`: every algebraic unit, then every stateful
    unit's inputs gathered."""

    def __init__(self, master: Master) -> None:
        self.master = master
        self.algebraic = {a.name: _Algebraic(master, a) for a in master.algebraic}

    def __call__(self, units: list[Unit] | None = None) -> None:
        """Evaluate the algebraic ``units`` (default: all, then gather every stateful unit's inputs)."""
        for a in self.master.algebraic if units is None else units:
            self.algebraic[a.name]()
        if units is None:
            for u in self.master.stateful:
                self.master._gather(u)

    @property
    def evaluations(self) -> int:
        return sum(a.evaluations for a in self.algebraic.values())


def _c_function(dll: Any, name: str, proto: Any) -> Any:
    return proto(ctypes.cast(getattr(dll, name), ctypes.c_void_p).value)


def _address(a: np.ndarray, n: int) -> int:
    """The data address of ``a`` when C may read or write ``n`` doubles there directly, else 0."""
    ok = a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable and a.size == n
    return int(a.ctypes.data) if ok and n else 0


class _Fmu:
    """The C entry points of one started model-exchange unit, its slice of ``X`` and the addresses
    of its output and input vectors in ``master`` (the FMU reads and writes them in place)."""

    def __init__(self, unit: FmuModelExchangeUnit, offset: int, master: Master) -> None:
        fmu = unit.fmu
        assert fmu is not None
        dll = fmu.dll
        self.unit, self.comp, self.nx, self.offset = unit, fmu.component, unit.nx, 8 * offset
        self.set_time = dll.fmi3SetTime
        self.set_x = _c_function(dll, "fmi3SetContinuousStates", _STATES_FN)
        self.get_x = _c_function(dll, "fmi3GetContinuousStates", _STATES_FN)
        self.get_dx = _c_function(dll, "fmi3GetContinuousStateDerivatives", _STATES_FN)
        self.get_nominals = _c_function(dll, "fmi3GetNominalsOfContinuousStates", _STATES_FN)
        self.get_f64 = _c_function(dll, "fmi3GetFloat64", _FLOAT64_FN)
        self.set_f64 = _c_function(dll, "fmi3SetFloat64", _FLOAT64_FN)
        outs = [unit.vr[n] for n in unit.output_names()]
        ins = [unit.vr[n] for p in unit.inputs.values() for n in p.names]
        self.n_out, self.n_in = len(outs), len(ins)
        self._out_vr = np.array(outs, dtype=np.uint32)
        self._in_vr = np.array(ins, dtype=np.uint32)
        self.out_vr, self.in_vr = self._out_vr.ctypes.data, self._in_vr.ctypes.data
        self.y = master.outputs_of(unit.name)
        self.y_addr = _address(self.y, self.n_out)
        self.u_addr = _address(master.inputs_of(unit.name), self.n_in)


class _Cvode(CVodeSolver):
    """FMPy's CVODE with a right-hand side and a step calling the FMUs' C functions (no FMPy wrapper
    between)."""

    def __init__(self, system: System, **kwargs: Any) -> None:
        self._system = system
        self.status = 0
        super().__init__(**kwargs)
        fast_cvode.quiet(self)
        self._x_addr = int(_NV_ADDR(self.x))  # CVODE's output vector

    def f(self, t: float, y: Any, ydot: Any, user_data: Any) -> int:
        sys_ = self._system
        py, st = _NV_ADDR(y), 0
        for e in sys_.fmus:
            st = max(st, e.set_time(e.comp, t), e.set_x(e.comp, py + e.offset, e.nx))
        st = max(st, sys_.evaluate())
        pdy = _NV_ADDR(ydot)
        for e in sys_.fmus:
            st = max(st, e.get_dx(e.comp, pdy + e.offset, e.nx))
        if st > 1:  # discard, error, fatal: CVODE fails the step, the system reports it
            self.status = max(self.status, st)
            return -1
        return 0

    def step(self, t: float, tNext: float) -> tuple[bool, Any, float]:
        """FMPy's step without reading the FMUs' states into CVODE's output vector first (``CVode``
        only writes it; the FMUs hold the states of the last step, a restart reads them)."""
        tret = _cv.sunrealtype(0.0)
        flag = _cv.CVode(self.cvode_mem, tNext, self.x, ctypes.byref(tret), _cv.CV_NORMAL)
        for e in self._system.fmus:
            e.set_x(e.comp, self._x_addr + e.offset, e.nx)
        if flag < 0:
            info = self.error_info or (flag, "", "", "")
            raise RuntimeError("CVode error (code {}) in module {}, function {}: {}".format(*info))
        return False, None, tret.value


class System:
    """The model-exchange units of a started ``master`` as one CVODE system from ``t0`` [s].

    ``rtol``: CVODE's relative tolerance (absolute: ``rtol × nominal``, FMPy's convention);
    ``max_steps``: CVODE steps per :meth:`step` at most.  The right-hand side calls the FMUs'
    C functions directly; the network (the algebraic units) is evaluated by the master."""

    def __init__(
        self,
        master: Master,
        t0: float,
        rtol: float,
        max_steps: int = MAX_STEPS,
        units: list[FmuModelExchangeUnit] | None = None,
        network: Network | None = None,
    ) -> None:
        self.master = master
        self.network = network or Network(master)
        every = [u for u in master.stateful if isinstance(u, FmuModelExchangeUnit)]
        self.me: list[FmuModelExchangeUnit] = every if units is None else list(units)
        needed = {a.name for u in self.me for a in master._upstream[u.name]}
        self.algebraic = [a for a in master.algebraic if a.name in needed]  # what the inputs depend on
        offsets = np.cumsum([0] + [u.nx for u in self.me]).tolist()
        self.fmus = [_Fmu(u, off, master) for u, off in zip(self.me, offsets, strict=False)]
        n_out = max([e.n_out for e in self.fmus] + [1])
        self._buf = np.zeros(n_out)
        self._buf_addr = self._buf.ctypes.data
        self._ubufs = {u.name: np.zeros(max(u.n_inputs, 1)) for u in self.me}
        self._ubuf_addr = {name: b.ctypes.data for name, b in self._ubufs.items()}
        self.solver = _Cvode(
            self,
            nx=int(offsets[-1]),
            nz=0,
            get_x=lambda px, _n: self._each(px, "get_x"),
            set_x=lambda px, _n: self._each(px, "set_x"),
            get_dx=lambda px, _n: self._each(px, "get_dx"),
            get_z=lambda z, nz: None,
            get_nominals=lambda px, _n: self._each(px, "get_nominals"),
            set_time=self.set_time,
            input=_NoInput(),
            startTime=t0,
            relativeTolerance=rtol,
            maxNumSteps=max_steps,
        )

    def _each(self, ptr: Any, call: str) -> None:
        address = ctypes.addressof(ptr.contents)
        for e in self.fmus:
            getattr(e, call)(e.comp, address + e.offset, e.nx)

    def set_time(self, t: float) -> int:
        """Set the time ``t`` [s] of every FMU; returns the worst FMI status."""
        st = 0
        for e in self.fmus:
            st = max(st, e.set_time(e.comp, t))
        return st

    def evaluate(self) -> int:
        """Read the outputs of the FMUs, evaluate the network and write the FMUs' inputs; returns
        the worst FMI status."""
        m, st = self.master, self.read_outputs()
        self.network(self.algebraic)
        for e in self.fmus:
            if not e.n_in:
                continue
            u = m._gather(e.unit)  # the master's input vector of the unit, updated in place
            addr = e.u_addr
            if not addr:
                name = e.unit.name
                self._ubufs[name][: e.n_in] = u
                addr = self._ubuf_addr[name]
            st = max(st, e.set_f64(e.comp, e.in_vr, e.n_in, addr, e.n_in))
        return st

    def read_outputs(self) -> int:
        """Copy the FMUs' outputs into the master's output vectors; returns the worst FMI status."""
        buf, addr, st = self._buf, self._buf_addr, 0
        for e in self.fmus:
            if e.y_addr:  # straight into the master's output vector
                st = max(st, e.get_f64(e.comp, e.out_vr, e.n_out, e.y_addr, e.n_out))
            else:
                st = max(st, e.get_f64(e.comp, e.out_vr, e.n_out, addr, e.n_out))
                e.y[:] = buf[: e.n_out]
        return st

    def step(self, t: float, t_next: float) -> None:
        """Integrate from ``t`` to ``t_next`` [s]; the FMUs and their outputs in the master are then at
        ``t_next`` (the caller evaluates the network: :meth:`Master.network`)."""
        solver = self.solver
        solver.status = 0
        try:
            solver.step(t, t_next)
        except RuntimeError as exc:
            what = f"FMU error status {solver.status} in a right-hand side" if solver.status > 1 else str(exc)
            raise SimulationError("<monolithic>", "<states>", t, what) from None
        self.set_time(t_next)
        if self.read_outputs() > 1:
            raise SimulationError("<monolithic>", "<outputs>", t_next, "FMU error status in an output")

    def restart(self, t: float) -> None:
        """Restart CVODE at ``t`` [s] from the FMUs' states (after a discontinuity of an input)."""
        self.solver.reset(t)

    def stats(self) -> dict[str, int]:
        """CVODE's counters: right-hand sides (Jacobian columns included) and steps."""
        mem, v = self.solver.cvode_mem, ctypes.c_long()

        def get(name: str) -> int:
            getattr(_cv.sundials_cvode, name)(mem, ctypes.byref(v))
            return int(v.value)

        lin = get("CVodeGetNumLinRhsEvals")
        return {
            "rhs_evaluations": get("CVodeGetNumRhsEvals") + lin,
            "jacobian_rhs_evaluations": lin,
            "integrator_steps": get("CVodeGetNumSteps"),
        }


def run(master: Master, n_steps: int, records_t: list[float], records: list[np.ndarray]) -> str:
    """The fixed output grid of ``master`` (started) by one CVODE system per group of interacting
    units (:func:`components`); returns the run's status.

    Fills ``records_t``/``records`` like the co-simulation loop and sets the master's counters."""
    s = master.settings
    reason = obstacle(master)
    if reason:
        raise CosimError(f"the monolithic algorithm cannot run: {reason}")
    rtol = min((u.rtol for u in master.stateful if isinstance(u, FmuModelExchangeUnit)), default=1e-6)
    network = Network(master)
    systems = [System(master, s.start_time, rtol, units=g, network=network) for g in components(master)]
    try:
        for system in systems:
            system.set_time(s.start_time)
            system.evaluate()
        for k in range(n_steps):
            t = s.start_time + k * s.step
            t_next = s.start_time + (k + 1) * s.step
            for system in systems:
                system.step(t, t_next)
            network()
            master._n.accepted += 1
            master._check(t_next)
            stopped = bool(master.monitors) and _watch(master, systems, t_next)
            if master._record_fixed(k, n_steps, stopped, records_t, records):
                return "stopped"
    finally:
        stats = [system.stats() for system in systems]
        master.extra_stats = {k: sum(st[k] for st in stats) for k in stats[0]} if stats else {}
        master.extra_stats["monolithic_systems"] = len(systems)
        master.extra_stats["algebraic_evaluations"] = network.evaluations
    return "ok"


def _watch(master: Master, systems: list[System], t: float) -> bool:
    """The master's limit monitors at ``t``; a new event (a driver cut) restarts every system."""
    events = len(master.events)
    master._hist = [(t, master._Y.copy(), master._U.copy())]
    stop = master._watch(t)
    if len(master.events) != events:
        for system in systems:
            system.evaluate()
            system.restart(t)
    return stop


__all__ = ["FALLBACK", "Network", "System", "chooses_monolithic", "components", "obstacle", "resolve", "run"]
