"""Standalone FMUs of a scene's units: FMI 3.0 and FMI 2.0 co-simulation, FMI 2.0 model exchange.

Every unit a scene builds becomes an FMU (docs/export.md, "FMUs"):

* the model-exchange units (finger, coil, plate, ...): their :class:`~cosim_models.block.Block`
  with the scene's parameter values and initial states;
* the magnetic interaction with the dipole or U-core law (a :class:`~cosim.units.native.CasadiUnit`):
  an algebraic FMU, no states, direct feedthrough;
* the fixed magnets (:class:`~cosim.units.native.ConstantUnit`): constant outputs, one parameter
  ``<output>_value`` each.

Each FMU is the CasADi function ``f(x, u, p) -> (xdot, y)`` of the block and its forward
derivative, generated as C by ``casadi.CodeGenerator``, compiled with gcc together with one of
the templates in ``templates/`` (``fmi3cs.c``, ``fmi2.c``; the model core and the embedded
Radau IIA integrator in ``cosim_core.h``) into a shared library that needs only libc and libm.
FMUs are cached by content hash in ``<fmu_dir>/export/``, like :mod:`cosim.assembly.build`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import casadi as ca
import fmpy
import numpy as np

from cosim.assembly import build
from cosim.errors import BuildError, CosimError
from cosim.export import model_description as xml
from cosim.units.native import CasadiUnit, ConstantUnit

if TYPE_CHECKING:
    from cosim.assembly.builder import Assembly
    from cosim.config.scene import Scene

Kind = Literal["cs3", "cs2", "me2"]
KINDS: tuple[Kind, ...] = ("cs3", "cs2", "me2")
EXPORT_FORMAT = 1
"""Version of the export (templates, XML layout); part of the content hash."""
TEMPLATES = Path(__file__).parent / "templates"
DEFAULT_RTOL = 1e-6
"""Relative tolerance of the embedded integrator unless the importer gives one [1]."""
PLATFORM = {"cs3": "x86_64-linux", "cs2": "linux64", "me2": "linux64"}


@dataclass(frozen=True)
class ScalarVar:
    """A scalar of an exported block: name, SI unit, description and start value."""

    name: str
    unit: str
    description: str = ""
    start: float = 0.0


@dataclass(frozen=True)
class ExportBlock:
    """What an FMU is generated from: ``f(x, u, p) -> (xdot, y)`` and its scalars in order."""

    name: str
    function: ca.Function
    states: tuple[ScalarVar, ...]
    inputs: tuple[ScalarVar, ...]
    params: tuple[ScalarVar, ...]
    outputs: tuple[ScalarVar, ...]
    description: str = ""
    tunable: bool = True
    input_refs: tuple[tuple[int, float], ...] = ()
    """Deviation inputs ``(index into inputs, reference)``: the FMU takes ``delta_<input>`` and the
    model sees ``reference + delta`` (:func:`with_deviations`)."""
    output_refs: tuple[tuple[int, float], ...] = ()
    """Outputs also given as deviations ``delta_<output> = output - reference``: ``(index, reference)``."""


DELTA = "delta_"
"""Prefix of a deviation input or output (``delta_force_x``); its reference is ``reference_<name>``."""
REFERENCE = "reference_"


@dataclass(frozen=True)
class PortSpec:
    """A port of an exported FMU: the master's port name, its unit and its FMU scalars."""

    name: str
    unit: str
    variables: tuple[str, ...]
    start: tuple[float, ...] | None = None


@dataclass(frozen=True)
class ParamSpec:
    """A parameter of an exported FMU (its start value is the scene's value)."""

    name: str
    value: float
    unit: str
    description: str = ""


@dataclass(frozen=True)
class ExportedFMU:
    """One exported FMU: the unit it stands for, its file, ports, parameters, tolerances."""

    unit: str
    kind: Kind
    path: Path
    model_identifier: str
    fmi_version: str
    inputs: tuple[PortSpec, ...]
    outputs: tuple[PortSpec, ...]
    parameters: tuple[ParamSpec, ...]
    rtol: float
    atol: float
    stateful: bool
    content_hash: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


def _c_name(name: str) -> str:
    out = "".join(ch if ch.isalnum() else "_" for ch in name)
    return out if out[:1].isalpha() else f"m_{out}"


def from_block(block: Any, input_starts: dict[str, float] | None = None) -> ExportBlock:
    """The export block of a :class:`cosim_models.block.Block` (its ``p0`` and ``x0`` as starts)."""
    starts = input_starts or {}
    return ExportBlock(
        name=block.name,
        function=block.function,
        states=tuple(
            ScalarVar(v.name, v.unit, v.description, float(x))
            for v, x in zip(block.states, block.x0, strict=True)
        ),
        inputs=tuple(
            ScalarVar(v.name, v.unit, v.description, float(starts.get(v.name, 0.0))) for v in block.inputs
        ),
        params=tuple(
            ScalarVar(v.name, v.unit, v.description, float(p))
            for v, p in zip(block.params, block.p0, strict=True)
        ),
        outputs=tuple(ScalarVar(v.name, v.unit, v.description) for v in block.outputs),
        description=(block.function.name() or block.name),
    )


def _scalars(ports: dict[str, Any], starts: dict[str, float] | None = None) -> tuple[ScalarVar, ...]:
    starts = starts or {}
    return tuple(
        ScalarVar(n, port.unit, f"{port.name} [{port.unit}]", float(starts.get(n, 0.0)))
        for port in ports.values()
        for n in port.names
    )


def from_casadi_unit(
    name: str, unit: CasadiUnit, input_starts: dict[str, float] | None = None
) -> ExportBlock:
    """An algebraic unit ``y = g(u)`` as a block without states or parameters."""
    u = ca.MX.sym("u", unit.n_inputs)
    y = unit.function(u)
    x, p = ca.MX.sym("x", 0), ca.MX.sym("p", 0)
    f = ca.Function(name, [x, u, p], [ca.MX(0, 1), y], ["x", "u", "p"], ["xdot", "y"])
    return ExportBlock(
        name=name,
        function=f,
        states=(),
        inputs=_scalars(unit.inputs, input_starts),
        params=(),
        outputs=_scalars(unit.outputs_),
        description=f"algebraic unit {unit.name}",
    )


def from_constant_unit(name: str, unit: ConstantUnit) -> ExportBlock:
    """Constant outputs ``y = p``: one parameter ``<output>_value`` per output scalar."""
    outs = _scalars(unit.outputs_)
    values = unit.outputs()
    p = ca.MX.sym("p", len(outs))
    f = ca.Function(
        name, [ca.MX.sym("x", 0), ca.MX.sym("u", 0), p], [ca.MX(0, 1), p], ["x", "u", "p"], ["xdot", "y"]
    )
    params = tuple(
        ScalarVar(f"{o.name}_value", o.unit, f"constant value of {o.name}", float(v))
        for o, v in zip(outs, values, strict=True)
    )
    return ExportBlock(name, f, (), (), params, outs, f"constant unit {unit.name}", tunable=False)


def with_deviations(eb: ExportBlock, inputs: dict[str, float], outputs: dict[str, float]) -> ExportBlock:
    """``eb`` with the named inputs carried as deviations from the given references and the named
    outputs also given as deviations (``cosim export --target fmpy``, docs/export.md)."""
    in_index = {v.name: k for k, v in enumerate(eb.inputs)}
    out_index = {v.name: k for k, v in enumerate(eb.outputs)}
    for name in set(inputs) - set(in_index) | set(outputs) - set(out_index):
        raise CosimError(f"block {eb.name}: no input or output '{name}' to carry as a deviation")
    return dataclasses.replace(
        eb,
        input_refs=tuple(sorted((in_index[n], float(r)) for n, r in inputs.items())),
        output_refs=tuple(sorted((out_index[n], float(r)) for n, r in outputs.items())),
    )


def content_hash(
    eb: ExportBlock, kind: Kind, experiment: tuple[float, float, float], defines: tuple[str, ...] = ()
) -> str:
    """SHA-256 over the function, the scalars and starts, the kind, the experiment and the templates."""
    h = hashlib.sha256()
    h.update(eb.function.serialize().encode())
    data = {
        "name": eb.name,
        "vars": [
            [[v.name, v.unit, v.description, repr(v.start)] for v in group]
            for group in (eb.states, eb.inputs, eb.params, eb.outputs)
        ],
        "tunable": eb.tunable,
        "deviations": [[[k, repr(r)] for k, r in refs] for refs in (eb.input_refs, eb.output_refs)],
        "kind": kind,
        "defines": list(defines),
        "experiment": [repr(x) for x in experiment],
        "format": EXPORT_FORMAT,
        "casadi": build.CASADI_VERSION,
    }
    h.update(json.dumps(data, sort_keys=True).encode())
    for src in sorted(TEMPLATES.iterdir()):
        h.update(src.name.encode() + src.read_bytes())
    return h.hexdigest()


def _variables(eb: ExportBlock, kind: Kind) -> tuple[xml.Variable, ...]:
    nx, nu, npar, ny = len(eb.states), len(eb.inputs), len(eb.params), len(eb.outputs)
    vr_x, vr_u = 1, 1 + nx
    vr_p = vr_u + nu
    vr_x0 = vr_p + npar
    vr_y = vr_x0 + nx
    vr_dx = vr_y + ny
    vr_st = vr_dx + nx
    vr_ur = vr_st + 3
    vr_yr = vr_ur + len(eb.input_refs)
    vr_yd = vr_yr + len(eb.output_refs)
    V = xml.Variable
    out = [V("time", 0, "time", "s", "simulation time")]
    out += [V(s.name, vr_x + k, "state", s.unit, s.description) for k, s in enumerate(eb.states)]
    coded = {k for k, _ in eb.input_refs}
    out += [
        V(f"{DELTA}{s.name}", vr_u + k, "input", s.unit, f"{s.name} - {REFERENCE}{s.name}", 0.0)
        if k in coded
        else V(s.name, vr_u + k, "input", s.unit, s.description, s.start)
        for k, s in enumerate(eb.inputs)
    ]
    out += [
        V(s.name, vr_p + k, "parameter", s.unit, s.description, s.start, eb.tunable)
        for k, s in enumerate(eb.params)
    ]
    out += [
        V(f"{s.name}_start", vr_x0 + k, "start", s.unit, f"initial value of {s.name}", s.start)
        for k, s in enumerate(eb.states)
    ]
    out += [V(s.name, vr_y + k, "output", s.unit, s.description) for k, s in enumerate(eb.outputs)]
    out += [
        V(
            f"der({s.name})",
            vr_dx + k,
            "derivative",
            _per_second(s.unit),
            f"time derivative of {s.name}",
            None,
            False,
            vr_x + k,
        )
        for k, s in enumerate(eb.states)
    ]
    if kind != "me2":
        out += [V(n, vr_st + k, "stat", "", d) for k, (n, d) in enumerate(xml.STATS)]
    for base, refs, group in ((vr_ur, eb.input_refs, eb.inputs), (vr_yr, eb.output_refs, eb.outputs)):
        out += [
            V(
                f"{REFERENCE}{group[i].name}",
                base + j,
                "parameter",
                group[i].unit,
                f"reference of {DELTA}{group[i].name} (the consistent initial value)",
                r,
                False,
            )
            for j, (i, r) in enumerate(refs)
        ]
    out += [
        V(
            f"{DELTA}{eb.outputs[i].name}",
            vr_yd + j,
            "output",
            eb.outputs[i].unit,
            f"{eb.outputs[i].name} - {REFERENCE}{eb.outputs[i].name}",
        )
        for j, (i, _) in enumerate(eb.output_refs)
    ]
    return tuple(out)


def _per_second(unit: str) -> str:
    if unit in ("", "1"):
        return "1/s"
    return f"{unit}/s" if "/" not in unit else f"{unit}.s-1"


def _dependencies(
    eb: ExportBlock,
) -> tuple[dict[int, tuple[int, ...]], dict[int, tuple[int, ...]], dict[int, tuple[int, ...]]]:
    """Structural dependencies (CasADi Jacobian sparsity): outputs on inputs, outputs on states,
    derivatives on inputs and states, as value references."""
    nx, nu, npar, ny = len(eb.states), len(eb.inputs), len(eb.params), len(eb.outputs)
    vr_x, vr_u = 1, 1 + nx
    vr_y = vr_u + nu + npar + nx
    vr_dx = vr_y + ny

    def rows(oind: int, iind: int, n_out: int, n_in: int) -> list[list[int]]:
        if n_out == 0 or n_in == 0:
            return [[] for _ in range(n_out)]
        sp = eb.function.jac_sparsity(oind, iind)
        dense = np.array(ca.DM(sp, 1).full(), dtype=bool)
        return [list(np.nonzero(dense[r])[0]) for r in range(n_out)]

    y_u, y_x = rows(1, 1, ny, nu), rows(1, 0, ny, nx)
    d_u, d_x = rows(0, 1, nx, nu), rows(0, 0, nx, nx)
    out_u = {vr_y + r: tuple(vr_u + int(c) for c in y_u[r]) for r in range(ny)}
    out_x = {vr_y + r: tuple(vr_x + int(c) for c in y_x[r]) for r in range(ny)}
    der = {
        vr_dx + r: tuple(sorted([vr_x + int(c) for c in d_x[r]] + [vr_u + int(c) for c in d_u[r]]))
        for r in range(nx)
    }
    vr_yd = vr_dx + nx + 3 + len(eb.input_refs) + len(eb.output_refs)
    for j, (i, _) in enumerate(eb.output_refs):  # a deviation output depends on what its output does
        out_u[vr_yd + j], out_x[vr_yd + j] = out_u[vr_y + i], out_x[vr_y + i]
    return out_u, out_x, der


def _config_h(
    eb: ExportBlock, kind: Kind, cname: str, token: str, rtol: float, variables: tuple[xml.Variable, ...]
) -> str:
    nx, nu, npar, ny = len(eb.states), len(eb.inputs), len(eb.params), len(eb.outputs)
    nud, nyd = len(eb.input_refs), len(eb.output_refs)
    nvr = 1 + 3 * nx + nu + npar + ny + 3 + nud + 2 * nyd
    start = [0.0] * nvr
    for v in variables:
        if v.start is not None:
            start[v.vr] = v.start
    for k, s in enumerate(eb.states):  # the states start at their *_start values
        start[1 + k] = s.start
    values = ",\n  ".join(repr(float(x)) for x in start)
    lines = [
        f"/* generated by cosim.export for block {eb.name} ({kind}) */",
        f"#define NX {nx}",
        f"#define NU {nu}",
        f"#define NP {npar}",
        f"#define NY {ny}",
        f"#define MODEL_F {cname}_f",
        f"#define MODEL_F_WORK {cname}_f_work",
        f"#define MODEL_FWD {cname}_fwd",
        f"#define MODEL_FWD_WORK {cname}_fwd_work",
        f"#define DEFAULT_RTOL {rtol!r}",
        f"#define DEFAULT_ATOL {rtol!r}",
        f'#define INSTANTIATION_TOKEN "{token}"',
        "#define FMU_KIND_ME" if kind == "me2" else "#define FMU_KIND_CS",
        f"static const double START[{nvr}] = {{\n  {values}}};",
    ]
    for macro, array, refs in (("NUD", "UD_INDEX", eb.input_refs), ("NYD", "YD_INDEX", eb.output_refs)):
        if refs:  # deviation ports (cosim_core.h); none: the FMU as without them
            lines += [f"#define {macro} {len(refs)}"]
            lines += [f"static const int {array}[{len(refs)}] = {{{', '.join(str(i) for i, _ in refs)}}};"]
    lines.append("")
    return "\n".join(lines)


def _generate_model(eb: ExportBlock, cname: str, work: Path) -> Path:
    """``<cname>_f`` and ``<cname>_fwd`` as C (casadi.CodeGenerator)."""
    f = eb.function
    x, u, p = (ca.MX.sym(n, f.size1_in(k)) for k, n in enumerate(("x", "u", "p")))
    dx, du, dp = (ca.MX.sym(n, f.size1_in(k)) for k, n in enumerate(("dx", "du", "dp")))
    xdot, y = f(x, u, p)
    fwd = f.forward(1)
    dxdot, dy = fwd(x, u, p, xdot, y, dx, du, dp)
    main = ca.Function(f"{cname}_f", [x, u, p], [xdot, y])
    deriv = ca.Function(f"{cname}_fwd", [x, u, p, dx, du, dp], [dxdot, dy])
    cg = ca.CodeGenerator("model.c", {"with_header": False})
    cg.add(main)
    cg.add(deriv)
    cg.generate(str(work) + os.sep)
    return work / "model.c"


def _gcc(args: list[str], what: str) -> None:
    proc = subprocess.run([build.compiler(), *args], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        first = (proc.stderr.strip().splitlines() or ["unknown error"])[0]
        raise BuildError(f"compiling {what} failed: {first}")


def _model_object(eb: ExportBlock, cname: str, cache: Path, digest: str) -> Path:
    """The compiled model functions (one object per block, shared by the three kinds)."""
    obj = cache / f"{cname}-{digest[:12]}.o"
    if obj.exists():
        return obj
    with tempfile.TemporaryDirectory(prefix=f"cosim-export-{cname}-") as tmp:
        src = _generate_model(eb, cname, Path(tmp))
        opt = "-O1" if src.stat().st_size > 1_000_000 else "-O2"
        part = Path(tmp) / "model.o"
        _gcc(
            ["-c", "-fPIC", opt, "-fvisibility=hidden", "-DCASADI_SYMBOL_EXPORT=", str(src), "-o", str(part)],
            f"model {eb.name}",
        )
        partial = obj.with_suffix(f".o.tmp{os.getpid()}")
        shutil.move(str(part), partial)
        os.replace(partial, obj)
    return obj


def _function_digest(eb: ExportBlock) -> str:
    return hashlib.sha256(eb.function.serialize().encode() + build.CASADI_VERSION.encode()).hexdigest()


def export_block(
    eb: ExportBlock,
    kind: Kind,
    stop_time: float = 1.0,
    step: float = 1e-3,
    rtol: float = DEFAULT_RTOL,
    force: bool = False,
    defines: tuple[str, ...] = (),
) -> tuple[Path, str]:
    """Build (or reuse) the FMU of ``eb`` of ``kind``; returns its cached path and content hash.

    ``stop_time`` [s], ``step`` [s] and ``rtol`` [1] are the default experiment; ``defines`` are
    preprocessor macros of the template (benchmarks: ``COSIM_RESTART_EACH_STEP``)."""
    if kind not in KINDS:
        raise CosimError(f"unknown FMU kind '{kind}' (expected {', '.join(KINDS)})")
    digest = content_hash(eb, kind, (stop_time, step, rtol), defines)
    cache = build.fmu_dir() / "export"
    cache.mkdir(parents=True, exist_ok=True)
    cname = _c_name(f"{eb.name}_{kind}")
    target = cache / f"{cname}-{digest[:12]}.fmu"
    if target.exists() and not force:
        return target, digest
    token = "{" + str(uuid.UUID(digest[:32])) + "}"
    model_c = _c_name(eb.name)
    obj = _model_object(eb, model_c, cache, _function_digest(eb))
    variables = _variables(eb, kind)
    out_u, out_x, der = _dependencies(eb)
    desc = xml.Description(
        model_name=eb.name,
        model_identifier=cname,
        token=token,
        description=eb.description,
        stop_time=stop_time,
        step=step,
        rtol=rtol,
        variables=variables,
        output_deps=out_u,
        output_state_deps=out_x,
        derivative_deps=der,
    )
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    with tempfile.TemporaryDirectory(prefix=f"cosim-export-{cname}-") as tmp:
        work = Path(tmp)
        (work / "config.h").write_text(_config_h(eb, kind, model_c, token, rtol, variables))
        template = TEMPLATES / ("fmi3cs.c" if kind == "cs3" else "fmi2.c")
        lib = work / f"{cname}.so"
        _gcc(
            [
                "-shared",
                "-fPIC",
                "-O2",
                "-fvisibility=hidden",
                "-std=c99",
                *(f"-D{d}" for d in defines),
                f"-I{work}",
                f"-I{TEMPLATES}",
                f"-I{include}",
                str(template),
                str(obj),
                "-o",
                str(lib),
                "-lm",
            ],
            f"FMU {cname}",
        )
        partial = target.with_suffix(f".fmu.tmp{os.getpid()}")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", xml.write(desc, kind))
            z.write(lib, f"binaries/{PLATFORM[kind]}/{cname}.so")
        os.replace(partial, target)
    return target, digest


def _ports(
    ports: dict[str, Any], starts: dict[str, np.ndarray] | None = None, coded: frozenset[str] = frozenset()
) -> tuple[PortSpec, ...]:
    """The ports; a port whose scalars are all in ``coded`` is the deviation port ``delta_<port>``."""
    starts = starts or {}
    out = []
    for name, port in ports.items():
        fixed = starts.get(name)
        start = None if fixed is None else tuple(float(v) for v in np.asarray(fixed, dtype=float).reshape(-1))
        if set(port.names) <= coded:
            out.append(PortSpec(f"{DELTA}{name}", port.unit, tuple(f"{DELTA}{n}" for n in port.names), start))
        elif set(port.names) & coded:
            raise CosimError(f"port '{name}': deviations must cover the whole port")
        else:
            out.append(PortSpec(name, port.unit, tuple(port.names), start))
    return tuple(out)


def unit_block(assembly: Assembly, unit: Any) -> ExportBlock:
    """The export block of one unit of ``assembly`` (scene parameter values, initial states and
    fixed inputs as start values); a one-line error for a unit that cannot be exported."""
    fixed = {
        n: float(v)
        for (uname, port), values in assembly.fixed_inputs.items()
        if uname == unit.name
        for n, v in zip(unit.inputs[port].names, np.asarray(values, dtype=float).reshape(-1), strict=True)
    }
    if unit.name in assembly.blocks:
        return from_block(assembly.blocks[unit.name], fixed)
    if isinstance(unit, CasadiUnit):
        return from_casadi_unit(unit.name, unit, fixed)
    if isinstance(unit, ConstantUnit):
        return from_constant_unit(unit.name, unit)
    raise CosimError(
        f"unit '{unit.name}' ({type(unit).__name__}) cannot be exported as an FMU "
        "(exportable: model-exchange blocks, the dipole/ucore magnetics, fixed magnets)"
    )


Deviations = dict[str, tuple[dict[str, float], dict[str, float]]]
"""``unit -> (input scalar -> reference, output scalar -> reference)`` (:func:`with_deviations`)."""


def export_assembly_fmus(
    assembly: Assembly, kind: Kind, out_dir: Path | str, deviations: Deviations | None = None
) -> list[ExportedFMU]:
    """One FMU of ``kind`` per unit of ``assembly``, copied to ``out_dir/<unit>.fmu``.

    ``deviations``: the units' scalars carried as deviations from references (whole ports):
    their input ports become ``delta_<port>`` and their output ports get a ``delta_<port>`` twin."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    settings = assembly.settings
    rtol = float((assembly.scene.master or {}).get("rtol", DEFAULT_RTOL))
    exported = []
    for unit in assembly.units:
        eb = unit_block(assembly, unit)
        in_refs, out_refs = (deviations or {}).get(unit.name, ({}, {}))
        if in_refs or out_refs:
            eb = with_deviations(eb, in_refs, out_refs)
        path, digest = export_block(eb, kind, float(settings.stop_time), float(settings.step), rtol)
        dest = out / f"{unit.name}.fmu"
        shutil.copyfile(path, dest)
        starts = {port: v for (uname, port), v in assembly.fixed_inputs.items() if uname == unit.name}
        params = [ParamSpec(p.name, p.start, p.unit, p.description) for p in eb.params]
        params += [
            ParamSpec(f"{s.name}_start", s.start, s.unit, f"initial value of {s.name}") for s in eb.states
        ]
        for refs, group in ((eb.input_refs, eb.inputs), (eb.output_refs, eb.outputs)):
            params += [
                ParamSpec(
                    f"{REFERENCE}{group[i].name}", r, group[i].unit, f"reference of {DELTA}{group[i].name}"
                )
                for i, r in refs
            ]
        out_ports = _ports(unit.outputs_)
        if out_refs:
            out_ports += tuple(
                p for p in _ports(unit.outputs_, coded=frozenset(out_refs)) if p.name.startswith(DELTA)
            )
        stateful = bool(eb.states)
        exported.append(
            ExportedFMU(
                unit=unit.name,
                kind=kind,
                path=dest,
                model_identifier=_c_name(f"{eb.name}_{kind}"),
                fmi_version="3.0" if kind == "cs3" else "2.0",
                inputs=_ports(unit.inputs, starts, frozenset(in_refs)),
                outputs=out_ports,
                parameters=tuple(params),
                rtol=rtol if stateful and kind != "me2" else 0.0,
                atol=rtol if stateful and kind != "me2" else 0.0,
                stateful=stateful,
                content_hash=digest,
            )
        )
    return exported


def export_scene_fmus(
    scene: str | Path | Scene,
    kind: Kind,
    out_dir: Path | str,
    overrides: dict[str, object] | None = None,
    stop_time: float | None = None,
) -> list[ExportedFMU]:
    """Load and assemble ``scene`` (a bundled name, a path or a :class:`Scene`), then export
    every unit (:func:`export_assembly_fmus`)."""
    from cosim.assembly.builder import assemble
    from cosim.config import scene as scene_mod

    sc = scene if isinstance(scene, scene_mod.Scene) else scene_mod.load(str(scene), overrides or {})
    assembly = assemble(sc, stop_time)
    try:
        return export_assembly_fmus(assembly, kind, out_dir)
    finally:
        for unit in assembly.units:
            unit.close()
