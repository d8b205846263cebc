"""The co-simulation assembly as one monolithic CasADi ODE, for the optimal-control problem.

:func:`flatten` walks an :class:`~cosim.assembly.builder.Assembly` exactly as the
master does: every FMU unit contributes its CasADi block function
(``Assembly.blocks``, the very function its FMU is exported from), the
magnetic unit its CasADi function (:func:`cosim.units.magnetics.build_function`),
constant units their values, and the scene's connections wire inputs to
outputs.  One input (the scheduled coil voltage) becomes the control ``V``.
No equation is written a second time here.

Parameters, fixed inputs and constant outputs enter the flattened function as
a parameter vector ``P`` (values ``P0``), so the generated C code depends on
the scene's topology only and is compiled once (cached by content hash next
to the FMUs, :func:`compile_model`).  Derivatives (measured on the guidance
scene's 34-state model): CasADi's full symbolic Jacobian of the finger's
LDLᵀ-solved dynamics generates 73 MB of C (minutes of gcc), its forward
directional derivative 2 MB (compiled once, about 6 evaluations' cost per
column: exact, used by the NLP); central finite differences of the compiled
function cost 2 evaluations per column (used by CVODES for its Newton
iterations, where exactness does not matter).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from cosim.assembly import build
from cosim.assembly.build import CASADI_VERSION
from cosim.core import files
from cosim.errors import BuildError, CosimError
from cosim.units import CasadiUnit, ConstantUnit, Unit

CODE_FORMAT = 1
"""Version of the generated-code layout; part of the cache key."""


@dataclass
class FlatModel:
    """The assembly's ODE ``xdot = f(x, V, P)`` with symbolic access to every port.

    ``x`` stacks the states of the FMU units in ``Assembly.blocks`` order
    (``state_slices``); ``V`` is the scheduled input; ``P`` the parameter vector.
    """

    x: ca.MX
    V: ca.MX
    P: ca.MX
    xdot: ca.MX
    x0: np.ndarray
    P0: np.ndarray
    state_names: list[str]
    state_units: list[str]
    state_slices: dict[str, slice]
    _ports: dict[tuple[str, str], ca.MX] = field(default_factory=dict)
    _resolver: Any = None

    def port(self, unit: str, port: str) -> ca.MX:
        """Symbolic output ``unit.port`` as a function of ``(x, V, P)``."""
        key = (unit, port)
        if key not in self._ports:
            self._ports[key] = self._resolver.output(unit, port)
        return self._ports[key]

    def state(self, unit: str, name: str) -> ca.MX:
        """Symbolic state ``name`` of ``unit``."""
        sl = self.state_slices[unit]
        names = self.state_names[sl]
        return self.x[sl.start + names.index(f"{unit}.{name}")]


class _Resolver:
    def __init__(
        self,
        assembly: Any,
        control: tuple[str, str],
        V: ca.MX,
        functions: dict[str, ca.Function] | None = None,
    ) -> None:
        self.units: dict[str, Unit] = {u.name: u for u in assembly.units}
        self.functions = dict(functions or {})
        self.blocks = assembly.blocks
        self.control = control
        self.V = V
        self.sources = {(c.dst_unit, c.dst_port): (c.src_unit, c.src_port) for c in assembly.connections}
        self.fixed = assembly.fixed_inputs
        self.p_syms: list[ca.MX] = []
        self.p_vals: list[np.ndarray] = []
        self.x: dict[str, ca.MX] = {}
        self.block_p: dict[str, ca.MX] = {}
        self.fixed_syms: dict[tuple[str, str], ca.MX] = {}
        self.const_syms: dict[str, ca.MX] = {}
        self.y: dict[str, ca.MX] = {}
        self.alg: dict[str, ca.MX] = {}
        self.active: set[str] = set()
        for name, blk in self.blocks.items():
            self.x[name] = ca.MX.sym(f"x_{name}", len(blk.states))
            self.block_p[name] = self._param(f"p_{name}", np.asarray(blk.p0, dtype=float))

    def _param(self, name: str, value: np.ndarray) -> ca.MX:
        sym = ca.MX.sym(name, int(value.size))
        self.p_syms.append(sym)
        self.p_vals.append(np.asarray(value, dtype=float).reshape(-1))
        return sym

    def input(self, unit: str, port: str) -> ca.MX:
        key = (unit, port)
        if key == self.control:
            return self.V
        if key in self.sources:
            return self.output(*self.sources[key])
        if key in self.fixed:
            if key not in self.fixed_syms:
                self.fixed_syms[key] = self._param(f"u_{unit}_{port}", np.asarray(self.fixed[key]))
            return self.fixed_syms[key]
        raise CosimError(f"input {unit}.{port} is neither connected, fixed nor the scheduled input")

    def input_vector(self, unit: str, names: list[str], skip_connected: bool) -> ca.MX:
        """The unit's input vector in the order ``names`` (scalar variable names)."""
        values: dict[str, ca.MX] = {}
        for pname, port in self.units[unit].inputs.items():
            key = (unit, pname)
            if skip_connected and (key in self.sources or key == self.control):
                val = ca.MX.zeros(port.size)
            else:
                val = self.input(unit, pname)
            for k, n in enumerate(port.names):
                values[n] = val[k]
        return ca.vertcat(*[values[n] for n in names])

    def output(self, unit: str, port: str) -> ca.MX:
        u = self.units[unit]
        if port not in u.outputs_:
            raise CosimError(f"unit '{unit}' has no output '{port}'")
        sl = u.outputs_[port].slice
        if isinstance(u, ConstantUnit):
            if unit not in self.const_syms:
                self.const_syms[unit] = self._param(f"c_{unit}", u.outputs())
            return self.const_syms[unit][sl]
        if isinstance(u, CasadiUnit):
            if unit not in self.alg:
                if unit in self.active:
                    raise CosimError(f"algebraic loop through unit '{unit}'")
                self.active.add(unit)
                names = [n for p in u.inputs.values() for n in p.names]
                fn = self.functions.get(unit, u.function)
                self.alg[unit] = fn(self.input_vector(unit, names, skip_connected=False))
                self.active.discard(unit)
            return self.alg[unit][sl]
        if unit not in self.blocks:
            raise CosimError(f"unit '{unit}' has no CasADi block (cannot enter the optimal-control problem)")
        blk = self.blocks[unit]
        names = blk.names("outputs")
        idx = [names.index(n) for n in u.outputs_[port].names]
        if unit not in self.y:
            # outputs with the connected inputs set to zero: one call, checked below
            # to be independent of them (direct feedthrough would be an algebraic loop)
            u_in = self.input_vector(unit, blk.names("inputs"), skip_connected=True)
            self.y[unit] = blk.function(self.x[unit], u_in, self.block_p[unit])[1]
        ph = ca.MX.sym("u", len(blk.inputs))
        y_ph = blk.function(self.x[unit], ph, self.block_p[unit])[1]
        conn = [
            k
            for k, n in enumerate(blk.names("inputs"))
            if any(
                n in p.names and ((unit, pn) in self.sources or (unit, pn) == self.control)
                for pn, p in u.inputs.items()
            )
        ]
        dep = ca.Function("dep", [self.x[unit], ph, self.block_p[unit]], [y_ph[idx]])
        cols = set(dep.sparsity_jac(1, 0).get_col())
        if cols & set(conn):
            raise CosimError(
                f"output {unit}.{port} depends directly on a connected input: "
                "direct feedthrough is not supported by the optimal-control model"
            )
        return ca.vertcat(*[self.y[unit][k] for k in idx])


def flatten(
    assembly: Any, control: tuple[str, str], functions: dict[str, ca.Function] | None = None
) -> FlatModel:
    """The assembly's monolithic ODE with the input ``control = (unit, port)`` as ``V``.

    ``functions`` replaces the function of an algebraic unit by another with the same
    ports (the optimal-control problem uses the magnetic block without its contact law)."""
    V = ca.MX.sym("V")
    if control[0] not in assembly.blocks:
        raise CosimError(f"scheduled input {control[0]}.{control[1]}: '{control[0]}' is not an FMU part")
    inputs = assembly.blocks[control[0]].names("inputs")
    if control[1] not in inputs:  # e.g. a current-driven coil (input current_setpoint)
        raise CosimError(
            f"scheduled input {control[0]}.{control[1]}: '{control[0]}' has no input '{control[1]}' "
            f"(inputs: {', '.join(inputs)}; a schedule drives a voltage-driven coil)"
        )
    res = _Resolver(assembly, control, V, functions)
    xdots, names, units, slices = [], [], [], {}
    x0 = []
    offset = 0
    for name, blk in assembly.blocks.items():
        u_in = res.input_vector(name, blk.names("inputs"), skip_connected=False)
        xdots.append(blk.function(res.x[name], u_in, res.block_p[name])[0])
        names += [f"{name}.{s.name}" for s in blk.states]
        units += [s.unit for s in blk.states]
        slices[name] = slice(offset, offset + len(blk.states))
        offset += len(blk.states)
        x0.append(np.asarray(blk.x0, dtype=float))
    model = FlatModel(
        x=ca.vertcat(*res.x.values()),
        V=V,
        P=ca.MX(),  # set below, after every parameter symbol is known
        xdot=ca.vertcat(*xdots),
        x0=np.concatenate(x0),
        P0=np.zeros(0),
        state_names=names,
        state_units=units,
        state_slices=slices,
    )
    model._resolver = res
    return model


def finalize(model: FlatModel) -> None:
    """Fix the parameter vector after every port used has been resolved."""
    res = model._resolver
    model.P = ca.vertcat(*res.p_syms) if res.p_syms else ca.MX.sym("P", 0)
    model.P0 = np.concatenate(res.p_vals) if res.p_vals else np.zeros(0)


COMPILE_LOCK_WAIT_SECONDS = 900.0
"""How long a compile waits for another process compiling the same model [s]."""


def _record(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def _library_problem(lib: Path) -> str:
    """Why the cached library ``lib`` cannot be loaded ("" if it can): absent, no record, or a
    SHA-256 other than the one recorded when it was compiled (truncated, bit-flipped, replaced)."""
    if not lib.is_file():
        return "not built"
    try:
        recorded = _record(lib).read_text().strip()
    except OSError:
        return f"no record {_record(lib).name}"
    actual = files.sha256_file(lib)
    return "" if recorded == actual else f"SHA-256 {actual[:12]} differs from the recorded {recorded[:12]}"


def _compile_library(name: str, code: str, lib: Path, problem: str) -> None:
    """gcc ``code`` into ``lib`` and record its SHA-256: per-process source and output names, the
    library renamed into place (two processes compiling at once both succeed)."""
    cc = build.rebuild_compiler(lib, f"model ({problem})", problem)
    src = files.temporary_name(lib, ".c")
    tmp = files.temporary_name(lib, ".so")
    try:
        src.write_text(code)
        proc = subprocess.run(
            [cc, "-O1", "-shared", "-fPIC", "-o", str(tmp), str(src), "-lm"],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            last = (proc.stderr.strip().splitlines() or ["unknown error"])[-1]
            raise BuildError(f"compiling the optimal-control model '{name}' failed: {last}")
        digest = files.sha256_file(tmp)
        os.replace(tmp, lib)
        files.atomic_write_text(_record(lib), digest + "\n", "model record")
    except OSError as exc:
        raise files.io_error(lib, "compiled optimal-control model", exc) from None
    finally:
        src.unlink(missing_ok=True)
        tmp.unlink(missing_ok=True)


def compile_model(name: str, function: ca.Function, exact: bool = False) -> ca.Function:
    """``function`` compiled to C (gcc -O1), cached by content hash.

    Derivatives: ``exact`` compiles CasADi's forward and reverse directional derivatives and the
    forward derivative of the reverse one with it (exact Jacobians, one directional derivative per
    column; exact Hessians of ``lambda' f``, forward over reverse, one sweep per column: 4 ms per
    point on the guidance model); otherwise central finite differences of the compiled code (half
    the cost, accurate to about 1e-9, enough for a Newton iteration).
    The cached library is loaded only when its SHA-256 matches the one recorded at compile time
    (else it is compiled again)."""
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(function)
    if exact:
        reverse = function.reverse(1)
        for derivative in (function.forward(1), reverse, reverse.forward(1)):
            cg.add(derivative)
    code = cg.dump()
    digest = hashlib.sha256(f"{CODE_FORMAT}\n{CASADI_VERSION}\n{code}".encode()).hexdigest()[:12]
    folder = build.fmu_dir() / "schedule"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise files.io_error(folder, "optimal-control model cache", exc) from None
    lib = folder / f"{name}-{digest}.so"
    if _library_problem(lib):
        with files.lock(lib, "optimal-control model cache entry", wait=COMPILE_LOCK_WAIT_SECONDS):
            if problem := _library_problem(lib):  # another process may have built it meanwhile
                _compile_library(name, code, lib, problem)
    opts: dict[str, Any] = (
        {} if exact else {"enable_fd": True, "fd_method": "central", "fd_options": {"h": 1e-6}}
    )
    return ca.external(function.name(), str(lib), opts)
