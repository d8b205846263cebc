"""A scene as an SSP 1.0 archive (System Structure and Parameterization, ssp-standard.org).

``export_ssp(scene, out)`` writes one ``.ssp`` file (a ZIP archive):

* ``SystemStructure.ssd``: the system. One ``ssd:Component`` per unit of the
  scene (``source="resources/UNIT.fmu"``), with an ``ssd:Connector`` for every
  scalar input and output of its FMU (kind, ``ssc:Real`` with the unit); one
  ``ssd:Connection`` per scalar of every ``[[connections]]`` entry (a vector
  port ``tip_position`` is three connections ``tip_position_x/_y/_z``); the
  units (``ssd:Units``, SI base-unit exponents and factor, from
  :mod:`cosim.core.quantities`); the default experiment (start and stop time).
  SSP 1.0 has no field for the macro step, so the step goes into two
  annotations of the default experiment: ``com.opensimulationplatform``
  (``osp:FixedStepAlgorithm baseStepSize``, which libcosim reads) and
  ``org.cosim.master`` (every setting of the master: algorithm, step, order,
  rtol, limit monitors, the scene's ``[report]`` and its text), which
  :mod:`cosim.export.ssp_run` reads to run the archive back through our master.
* ``resources/UNIT.fmu``: the co-simulation FMUs of :mod:`cosim.export.fmus`
  (FMI 2.0 CS by default: libcosim and FMPy's SSP runner take only FMI 2.0).
* ``resources/UNIT.ssv``: the unit's parameter values (SSV 1.0), bound to its
  component by an ``ssd:ParameterBinding``: every FMU parameter with the
  scene's value (parameters of the block, initial states ``*_start``) and the
  inputs the scene fixes (the coil's ``voltage``, the finger's ``pressure``).
  The names are the FMU's variable names, as SSP 1.0 prescribes for a binding
  on a component.

The archive validates against the SSP 1.0 XML schemas that FMPy ships
(``fmpy/ssp/schema``, identical to the normative files of the standard);
``tests/integration/test_ssp.py`` checks that.
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lxml import etree

from cosim.core import quantities
from cosim.errors import CosimError
from cosim.export.engine_child import PARAMETER_SET  # every SSV's name: ecos applies sets by name

if TYPE_CHECKING:
    from cosim.assembly.builder import Assembly
    from cosim.config.scene import Scene
    from cosim.master.settings import LimitMonitor, MasterSettings

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
COSIM = "urn:cosim:ssp:1"
"""Namespace of the ``org.cosim.master`` annotation (read only by :mod:`cosim.export.ssp_run`)."""
COSIM_ANNOTATION = "org.cosim.master"
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_FILE = "SystemStructure.ssd"
FMI_KINDS = {"2": "cs2", "3": "cs3"}
"""``cosim export --fmi``: the co-simulation FMU kind of :mod:`cosim.export.fmus` inside the SSP."""
TARGETS = ("any", "fmpy")
"""``cosim export --target``: ``any`` connects the FMUs' own variables; ``fmpy`` connects
deviations from the consistent initial values (``delta_<name>``), for importers that start every
connection at 0 (FMPy's ``simulate_ssp``); it runs in every engine (docs/export.md)."""
_SI_BASE = {"m": "m", "kg": "kg", "s": "s", "A": "A", "K": "K", "rad": "rad"}


@dataclass(frozen=True)
class Variable:
    """A scalar FMU variable as the SSP sees it: name, unit and (inputs, parameters) a value."""

    name: str
    unit: str
    value: float | None = None


@dataclass(frozen=True)
class Component:
    """One ``ssd:Component``: a co-simulation FMU and its scalar interface.

    Every ``inputs`` entry with a ``value`` (the value the scene fixes, or for a connected input
    its consistent initial value) and every ``parameters`` entry go into the component's SSV file."""

    name: str
    fmu: Path
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]


@dataclass(frozen=True)
class Experiment:
    """The default experiment and the master settings recorded with it."""

    settings: MasterSettings
    monitors: tuple[LimitMonitor, ...] = ()
    report: dict[str, Any] | None = None
    scene_name: str = ""
    scene_text: str = ""
    fmi_kind: str = "cs2"
    target: str = "any"
    algebraic: tuple[str, ...] = ()
    """The units without states (magnetic block, fixed magnets): our master refreshes them instead of stepping them."""


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def _num(x: float) -> str:
    """A float as the shortest text that reads back bit-identically (``repr``)."""
    return repr(float(x))


def _unit_element(parent: etree._Element, unit: str) -> None:
    """``ssc:Unit name=UNIT`` with its SI base-unit exponents and factor."""
    try:
        parsed = quantities.parse(unit)
    except quantities.UnitError as exc:
        raise CosimError(f"SSP export: unit '{unit}' cannot be expressed in SI base units ({exc})") from None
    el = etree.SubElement(parent, _q(SSC, "Unit"), name=unit)
    base = {key: str(e) for key, e in zip(_SI_BASE.values(), parsed.dims, strict=True) if e}
    if parsed.factor != 1.0:
        base["factor"] = _num(parsed.factor)
    etree.SubElement(el, _q(SSC, "BaseUnit"), base)


def _units(parent: etree._Element, tag_ns: str, units: Iterable[str]) -> None:
    names = sorted(set(units))
    if names:
        el = etree.SubElement(parent, _q(tag_ns, "Units"))
        for unit in names:
            _unit_element(el, unit)


def parameter_set(component: Component) -> bytes:
    """The SSV 1.0 file of a component: its parameters and fixed inputs, with units."""
    root = etree.Element(
        _q(SSV, "ParameterSet"), nsmap={"ssv": SSV, "ssc": SSC}, version="1.0", name=PARAMETER_SET
    )
    params = etree.SubElement(root, _q(SSV, "Parameters"))
    values = [v for v in component.parameters + component.inputs if v.value is not None]
    for var in values:
        p = etree.SubElement(params, _q(SSV, "Parameter"), name=var.name)
        assert var.value is not None
        etree.SubElement(p, _q(SSV, "Real"), value=_num(var.value), unit=var.unit)
    _units(root, SSV, (v.unit for v in values))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _component(elements: etree._Element, comp: Component, connected: set[str]) -> None:
    """The component, with a connector for every output and every connected input (``connected``).

    The inputs the scene fixes get no connector: their values are in the SSV, and FMPy's SSP
    runner takes every input connector for a connected one (it fails, or silently reuses the
    previous connection, on an unconnected one)."""
    el = etree.SubElement(
        elements,
        _q(SSD, "Component"),
        name=comp.name,
        type="application/x-fmu-sharedlibrary",
        source=f"resources/{comp.name}.fmu",
    )
    connectors = etree.SubElement(el, _q(SSD, "Connectors"))
    inputs = tuple(v for v in comp.inputs if v.name in connected)
    for kind, variables in (("input", inputs), ("output", comp.outputs)):
        for var in variables:
            c = etree.SubElement(connectors, _q(SSD, "Connector"), name=var.name, kind=kind)
            etree.SubElement(c, _q(SSC, "Real"), unit=var.unit)
    bindings = etree.SubElement(el, _q(SSD, "ParameterBindings"))
    etree.SubElement(bindings, _q(SSD, "ParameterBinding"), source=f"resources/{comp.name}.ssv")


def _experiment(root: etree._Element, exp: Experiment) -> None:
    s = exp.settings
    de = etree.SubElement(
        root, _q(SSD, "DefaultExperiment"), startTime=_num(s.start_time), stopTime=_num(s.stop_time)
    )
    anns = etree.SubElement(de, _q(SSD, "Annotations"))
    osp = etree.SubElement(anns, _q(SSC, "Annotation"), type=OSP_ANNOTATION)
    alg = etree.SubElement(osp, _q(OSP, "Algorithm"))
    etree.SubElement(alg, _q(OSP, "FixedStepAlgorithm"), baseStepSize=_num(s.step))
    ours = etree.SubElement(anns, _q(SSC, "Annotation"), type=COSIM_ANNOTATION)
    run = etree.SubElement(
        ours,
        _q(COSIM, "Run"),
        scene=exp.scene_name,
        fmuKind=exp.fmi_kind,
        target=exp.target,
        algebraic=" ".join(exp.algebraic),
    )
    master = etree.SubElement(run, _q(COSIM, "Master"))
    for f in dataclasses.fields(s):
        value = getattr(s, f.name)
        if value is None:  # the default (extrapolation): left out, as in the scene
            continue
        if isinstance(value, tuple):
            text = " ".join(value)
        elif isinstance(value, bool):
            text = "true" if value else "false"
        elif isinstance(value, float):
            text = _num(value)
        else:
            text = str(value)
        master.set(f.name, text)
    for m in exp.monitors:
        etree.SubElement(
            run,
            _q(COSIM, "LimitMonitor"),
            unit=m.unit,
            output=m.output,
            policy=m.policy,
            cutInput=m.cut_input,
        )
    etree.SubElement(run, _q(COSIM, "Report")).text = json.dumps(exp.report or {}, sort_keys=True)
    etree.SubElement(run, _q(COSIM, "SceneText")).text = etree.CDATA(exp.scene_text)


def system_structure(
    name: str,
    components: list[Component],
    connections: list[tuple[str, str, str, str]],
    experiment: Experiment,
) -> bytes:
    """The ``SystemStructure.ssd`` text.

    ``connections``: scalar ``(start component, start variable, end component, end variable)``."""
    root = etree.Element(
        _q(SSD, "SystemStructureDescription"),
        # libcosim reads the prefix-qualified names and the attributes of osp:Algorithm as
        # children: every namespace is declared here, on the root, and nowhere below
        nsmap={"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "cosim": COSIM},
        version="1.0",
        name=name,
        generationTool="cosim",
    )
    system = etree.SubElement(root, _q(SSD, "System"), name=name)
    elements = etree.SubElement(system, _q(SSD, "Elements"))
    for comp in components:
        _component(elements, comp, {ec for _, _, ee, ec in connections if ee == comp.name})
    if connections:
        conns = etree.SubElement(system, _q(SSD, "Connections"))
        for se, sc, ee, ec in connections:
            etree.SubElement(
                conns,
                _q(SSD, "Connection"),
                startElement=se,
                startConnector=sc,
                endElement=ee,
                endConnector=ec,
            )
    _units(root, SSD, (v.unit for c in components for v in c.inputs + c.outputs))
    _experiment(root, experiment)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_ssp(
    out: Path,
    name: str,
    components: list[Component],
    connections: list[tuple[str, str, str, str]],
    experiment: Experiment,
) -> Path:
    """Write the archive: the SSD at its root, each FMU and SSV under ``resources/``."""
    out = Path(out)
    if out.suffix != ".ssp":
        raise CosimError(f"{out}: an SSP archive must end in .ssp")
    known = {c.name: c for c in components}
    for se, sc, ee, ec in connections:
        for unit, var, side in ((se, sc, "outputs"), (ee, ec, "inputs")):
            if unit not in known or var not in {v.name for v in getattr(known[unit], side)}:
                raise CosimError(
                    f"SSP export: connection {se}.{sc} -> {ee}.{ec}: no {side[:-1]} {unit}.{var}"
                )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".ssp.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_FILE, system_structure(name, components, connections, experiment))
        for comp in components:
            z.write(comp.fmu, f"resources/{comp.name}.fmu")
            z.writestr(f"resources/{comp.name}.ssv", parameter_set(comp))
    tmp.replace(out)
    return out


def _from_exported(fmu: Any, initial: dict[str, float]) -> Component:
    """A :class:`Component` from a :class:`cosim.export.fmus.ExportedFMU`; ``initial``: the consistent
    start value of each scalar input (:func:`initial_inputs`), for the inputs the scene does not fix."""

    def scalars(ports: Iterable[Any], with_start: bool) -> tuple[Variable, ...]:
        out = []
        for p in ports:
            starts = p.start if p.start is not None else tuple(initial.get(v) for v in p.variables)
            if not with_start:
                starts = (None,) * len(p.variables)
            out += [Variable(v, p.unit, s) for v, s in zip(p.variables, starts, strict=True)]
        return tuple(out)

    return Component(
        name=fmu.unit,
        fmu=Path(fmu.path),
        inputs=scalars(fmu.inputs, True),
        outputs=scalars(fmu.outputs, False),
        parameters=tuple(Variable(p.name, p.unit, p.value) for p in fmu.parameters),
    )


def initial_inputs(assembly: Assembly, settings: MasterSettings) -> dict[str, dict[str, float]]:
    """``unit -> {scalar input: value}`` at the start time: the consistent inputs our master computes
    before its first step (every output at its initial value, every connection applied).

    They go into the SSV files as start values of the connected inputs, so that an engine
    initialises every FMU at consistent inputs (the magnetic block has no value with both
    magnets at the origin, where inputs left at 0 would put them)."""
    from cosim.master.master import Master
    from cosim.master.settings import MasterSettings as Settings

    probe = Settings(
        algorithm="gauss-seidel",
        step=settings.step,
        start_time=settings.start_time,
        stop_time=settings.stop_time,
    )
    master = Master(list(assembly.units), list(assembly.connections), probe, assembly.fixed_inputs, [])
    try:
        master.start()
        return {
            u.name: {
                n: float(v)
                for n, v in zip(
                    (n for p in u.inputs.values() for n in p.names), master.inputs_of(u.name), strict=True
                )
            }
            for u in assembly.units
        }
    finally:
        for u in assembly.units:
            u.close()


def scalar_connections(assembly: Assembly, fmus: list[Any]) -> list[tuple[str, str, str, str]]:
    """Every port connection of the assembly as scalar FMU-variable connections (between the
    deviation ports ``delta_<port>`` where the FMUs have them)."""
    from cosim.export.fmus import DELTA

    by_unit = {f.unit: f for f in fmus}
    out = []
    for c in assembly.connections:
        srcs = {p.name: p for p in by_unit[c.src_unit].outputs}
        dsts = {p.name: p for p in by_unit[c.dst_unit].inputs}
        src = srcs.get(f"{DELTA}{c.src_port}") or srcs[c.src_port]
        dst = dsts.get(f"{DELTA}{c.dst_port}") or dsts[c.dst_port]
        if len(src.variables) != len(dst.variables):
            raise CosimError(
                f"SSP export: {c.src_unit}.{c.src_port} ({len(src.variables)}) and "
                f"{c.dst_unit}.{c.dst_port} ({len(dst.variables)}) differ in size"
            )
        out += [(c.src_unit, a, c.dst_unit, b) for a, b in zip(src.variables, dst.variables, strict=True)]
    return out


def deviations(
    assembly: Assembly, initial: dict[str, dict[str, float]]
) -> dict[str, tuple[dict[str, float], dict[str, float]]]:
    """The references of ``--target fmpy``: every connected input and every connected output,
    at its consistent initial value (``initial``: :func:`initial_inputs`).

    A connection then carries ``output - reference``, which is 0 at the start time: an importer
    that starts every connection at 0 hands each FMU its consistent initial inputs."""
    units = {u.name: u for u in assembly.units}
    out: dict[str, tuple[dict[str, float], dict[str, float]]] = {u: ({}, {}) for u in units}
    for c in assembly.connections:
        src = units[c.src_unit].outputs_[c.src_port].names
        dst = units[c.dst_unit].inputs[c.dst_port].names
        for a, b in zip(src, dst, strict=True):
            # the input's consistent initial value is its source's initial output
            out[c.dst_unit][0][b] = out[c.src_unit][1][a] = initial[c.dst_unit][b]
    return {u: refs for u, refs in out.items() if refs[0] or refs[1]}


def export_ssp(
    scene: str | Path | Scene,
    out: str | Path,
    fmi: str = "2",
    overrides: dict[str, Any] | None = None,
    stop_time: float | None = None,
    step: float | None = None,
    target: str = "any",
) -> Path:
    """Export ``scene`` (a bundled name, a file or a loaded scene) as the SSP archive ``out``.

    ``fmi``: ``"2"`` (FMI 2.0 co-simulation FMUs, the default) or ``"3"``; ``stop_time`` and
    ``step`` [s] override the scene's default experiment; ``target``: one of :data:`TARGETS`.
    Returns the path written."""
    from cosim.assembly import builder
    from cosim.config import scene as scene_mod
    from cosim.export import fmus as fmus_mod
    from cosim.master.settings import apply_scene_settings

    if fmi not in FMI_KINDS:
        raise CosimError(f"--fmi must be one of {', '.join(FMI_KINDS)}, got '{fmi}'")
    if target not in TARGETS:
        raise CosimError(f"--target must be one of {', '.join(TARGETS)}, got '{target}'")
    if Path(out).suffix != ".ssp":
        raise CosimError(f"{out}: an SSP archive must end in .ssp")
    sc = scene if isinstance(scene, scene_mod.Scene) else scene_mod.load(scene, overrides)
    assembly = builder.assemble(sc, stop_time=stop_time)
    settings = apply_scene_settings(assembly.settings, sc.master)
    if step is not None:
        if not step > 0:
            raise CosimError(f"macro step must be positive, got {step} s")
        settings.step = float(step)
    kind = FMI_KINDS[fmi]
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as tmp:
        initial = initial_inputs(assembly, settings)
        devs = deviations(assembly, initial) if target == "fmpy" else None
        exported = fmus_mod.export_assembly_fmus(assembly, kind, Path(tmp), devs)  # type: ignore[arg-type]
        if devs:  # a deviation input starts at 0: its reference is the consistent initial value
            initial = {u: v | {f"{fmus_mod.DELTA}{n}": 0.0 for n in v} for u, v in initial.items()}
        components = [_from_exported(f, initial[f.unit]) for f in exported]
        connections = scalar_connections(assembly, exported)
        experiment = Experiment(
            settings=settings,
            monitors=tuple(assembly.monitors),
            report=sc.report,
            scene_name=sc.name,
            scene_text=sc.text,
            fmi_kind=kind,
            target=target,
            algebraic=tuple(f.unit for f in exported if not f.stateful),
        )
        return write_ssp(Path(out), sc.name, components, connections, experiment)


__all__ = [
    "COSIM_ANNOTATION",
    "FMI_KINDS",
    "SSD_FILE",
    "Component",
    "Experiment",
    "Variable",
    "export_ssp",
    "parameter_set",
    "system_structure",
    "write_ssp",
]
