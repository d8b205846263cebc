"""Read an SSP 1.0 archive and run it through our master (``cosim run FILE.ssp``).

Every ``ssd:Component`` becomes an :class:`~cosim.units.fmu_cs.FmuCoSimulationUnit`
with the values of its ``ssd:ParameterBinding`` files (SSV) applied: FMU
parameters as parameters, values of unconnected inputs as the master's fixed
inputs.  The scalar ``ssd:Connection`` entries are grouped back into port
connections (``tip_position_x/_y/_z`` into ``tip_position``: the grouping of
:func:`cosim.units.protocol.group_ports`); a port connected only in part is an
error.  The master settings come from the ``org.cosim.master`` annotation that
:mod:`cosim.export.ssp` writes; an SSP from another tool runs with the master's
defaults, the default experiment's stop time and, if present, the
``com.opensimulationplatform`` fixed step.

``engine_like=True`` makes the run the fixed-step algorithm of the engines the
archive is compared with (libcosim, ecos, FMPy's SSP runner): every unit's
outputs are sampled only after its ``doStep`` (no consistent-output pass for
direct-feedthrough units), so the output of an algebraic FMU reaches the next
unit one macro step later, as it does there; and every input is held over the
macro step (extrapolation 0, whatever the archive's settings say).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import weakref
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np
from lxml import etree

from cosim.errors import CosimError, SimulationError
from cosim.export.ssp import COSIM, COSIM_ANNOTATION, OSP, OSP_ANNOTATION, SSC, SSD, SSD_FILE, SSV
from cosim.master.settings import Connection, LimitMonitor, MasterSettings
from cosim.units.fmu_cs import FmuCoSimulationUnit

NS = {"ssd": SSD, "ssc": SSC, "ssv": SSV, "osp": OSP, "cosim": COSIM}


class SspUnit(FmuCoSimulationUnit):
    """A component of an archive as a unit of our master: a co-simulation FMU unit that reads as
    NaN the outputs its FMU refuses to evaluate before the first step.

    Our master reads every stepped unit's outputs once right after ``initialize``, before the
    connections have given it consistent inputs, and reads them again once they have; an FMU
    may refuse that first read (the magnetic block with both magnets at the origin), and the
    second read replaces it before anything uses it.  After the first step a refusal is an
    error as usual."""

    _stepped = False

    def initialize(self, t0: float) -> None:
        super().initialize(t0)
        self._stepped = False

    def step(self, t: float, h: float) -> None:
        super().step(t, h)
        self._stepped = True

    def outputs(self) -> np.ndarray:
        try:
            return super().outputs()
        except SimulationError:
            if self._stepped:
                raise
            return np.full(self.n_outputs, np.nan)


@dataclass
class SspComponent:
    """One component: its FMU inside the unpacked archive, connectors and bound values."""

    name: str
    fmu: Path
    connectors: dict[str, str]  # name -> kind
    values: dict[str, float]  # from its ParameterBindings (SSV), by FMU variable name


@dataclass
class SspSystem:
    """An unpacked SSP archive (the directory lives as long as this object)."""

    path: Path
    name: str
    components: list[SspComponent]
    connections: list[tuple[str, str, str, str]]
    settings: MasterSettings
    monitors: list[LimitMonitor] = field(default_factory=list)
    report: dict[str, Any] | None = None
    scene_text: str = ""
    fmu_kind: str = ""
    algebraic: tuple[str, ...] = ()
    directory: Path = Path()


def _bad(path: Path, what: str) -> CosimError:
    return CosimError(f"{path}: {what}")


def _parse(path: Path, data: bytes, what: str) -> etree._Element:
    try:
        return etree.fromstring(data)
    except etree.XMLSyntaxError as exc:
        raise _bad(path, f"{what} is not well-formed XML ({exc})") from None


def _ssv_values(path: Path, root: etree._Element) -> dict[str, float]:
    out = {}
    for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS):
        real = p.find("ssv:Real", NS)
        if real is not None:
            try:
                out[str(p.get("name"))] = float(str(real.get("value")))
            except ValueError:
                raise _bad(
                    path, f"parameter '{p.get('name')}': value '{real.get('value')}' is not a number"
                ) from None
    return out


def _bindings(path: Path, directory: Path, el: etree._Element) -> dict[str, float]:
    values: dict[str, float] = {}
    for b in el.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        prefix = b.get("prefix", "")
        source = b.get("source")
        if source:
            file = directory / PurePosixPath(source)
            if not file.is_file():
                raise _bad(
                    path, f"component '{el.get('name')}': parameter source '{source}' not in the archive"
                )
            root = _parse(path, file.read_bytes(), source)
        else:
            root = b.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if root is None:
                continue
        values |= {k[len(prefix) :]: v for k, v in _ssv_values(path, root).items() if k.startswith(prefix)}
    return values


def _settings(path: Path, root: etree._Element) -> tuple[MasterSettings, list[LimitMonitor], dict[str, Any]]:
    settings = MasterSettings()
    de = root.find("ssd:DefaultExperiment", NS)
    extra: dict[str, Any] = {}
    monitors: list[LimitMonitor] = []
    if de is not None:
        settings.start_time = float(de.get("startTime", "0"))
        if de.get("stopTime") is not None:
            settings.stop_time = float(str(de.get("stopTime")))
        osp = de.find(
            f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']/osp:Algorithm/osp:FixedStepAlgorithm",
            NS,
        )
        if osp is not None:
            settings.step = float(str(osp.get("baseStepSize")))
        run = de.find(f"ssd:Annotations/ssc:Annotation[@type='{COSIM_ANNOTATION}']/cosim:Run", NS)
        if run is not None:
            master = run.find("cosim:Master", NS)
            for f in fields(MasterSettings):
                text = None if master is None else master.get(f.name)
                if text is None:
                    continue
                current = getattr(settings, f.name)
                if isinstance(current, tuple):
                    setattr(settings, f.name, tuple(text.split()))
                elif isinstance(current, bool):
                    setattr(settings, f.name, text == "true")
                else:  # None: the default extrapolation, an int when set
                    setattr(settings, f.name, int(text) if current is None else type(current)(text))
            for m in run.iterfind("cosim:LimitMonitor", NS):
                monitors.append(
                    LimitMonitor(
                        str(m.get("unit")), str(m.get("output")), str(m.get("policy")), m.get("cutInput", "")
                    )
                )
            report = run.findtext("cosim:Report", default="", namespaces=NS)
            extra = {
                "report": json.loads(report) if report else None,
                "scene_text": run.findtext("cosim:SceneText", default="", namespaces=NS),
                "fmu_kind": run.get("fmuKind", ""),
                "algebraic": tuple(run.get("algebraic", "").split()),
                "scene": run.get("scene", ""),
            }
    return settings, monitors, extra


def _unpack(path: Path) -> tuple[Path, str | None]:
    """The directory holding the archive's files, and the temporary directory to remove (or None)."""
    if not path.exists():
        raise _bad(path, "SSP archive not found")
    if path.is_dir():
        return path, None
    tmp = tempfile.mkdtemp(prefix="cosim-ssp-run-")
    try:
        with zipfile.ZipFile(path) as z:
            z.extractall(tmp)
    except zipfile.BadZipFile:
        shutil.rmtree(tmp, True)
        raise _bad(path, "not an SSP archive (not a ZIP file)") from None
    return Path(tmp), tmp


def _components(path: Path, directory: Path, system: etree._Element) -> list[SspComponent]:
    if system.find("ssd:Elements/ssd:System", NS) is not None:
        raise _bad(path, "nested systems are not supported")
    components = []
    for el in system.iterfind("ssd:Elements/ssd:Component", NS):
        name, source = str(el.get("name")), str(el.get("source"))
        if el.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
            raise _bad(path, f"component '{name}': only FMU components are supported (type {el.get('type')})")
        fmu = directory / PurePosixPath(source)
        if not fmu.is_file():
            raise _bad(path, f"component '{name}': FMU '{source}' not in the archive")
        connectors = {
            str(c.get("name")): str(c.get("kind")) for c in el.iterfind("ssd:Connectors/ssd:Connector", NS)
        }
        components.append(SspComponent(name, fmu, connectors, _bindings(path, directory, el)))
    return components


def _connections(path: Path, system: etree._Element) -> list[tuple[str, str, str, str]]:
    out = []
    for c in system.iterfind("ssd:Connections/ssd:Connection", NS):
        se, sc, ee, ec = (c.get(k) for k in ("startElement", "startConnector", "endElement", "endConnector"))
        if se is None or ee is None:
            raise _bad(path, f"connection {sc} -> {ec}: connections to system connectors are not supported")
        out.append((str(se), str(sc), str(ee), str(ec)))
    return out


def read(path: str | Path) -> SspSystem:
    """Unpack and read an SSP archive (or a directory holding ``SystemStructure.ssd``)."""
    path = Path(path)
    directory, tmp = _unpack(path)
    ssd = directory / SSD_FILE
    if not ssd.is_file():
        raise _bad(path, f"no {SSD_FILE} in the archive")
    root = _parse(path, ssd.read_bytes(), SSD_FILE)
    system = root.find("ssd:System", NS)
    if root.tag != f"{{{SSD}}}SystemStructureDescription" or system is None:
        raise _bad(path, f"{SSD_FILE} is not an SSP 1.0 system structure description")
    components = _components(path, directory, system)
    connections = _connections(path, system)
    settings, monitors, extra = _settings(path, root)
    sys_ = SspSystem(
        path=path,
        name=extra.get("scene") or str(root.get("name")),
        components=components,
        connections=connections,
        settings=settings,
        monitors=monitors,
        report=extra.get("report"),
        scene_text=extra.get("scene_text", ""),
        fmu_kind=extra.get("fmu_kind", ""),
        algebraic=extra.get("algebraic", ()),
        directory=directory,
    )
    if tmp is not None:
        weakref.finalize(sys_, shutil.rmtree, tmp, True)
    return sys_


@dataclass
class SspAssembly:
    """What an SSP turns into for the master (the counterpart of an ``Assembly``)."""

    system: SspSystem
    units: list[Any]
    connections: list[Connection]
    fixed_inputs: dict[tuple[str, str], np.ndarray]


def _port_of(unit: Any, side: str) -> dict[str, tuple[str, int]]:
    """FMU variable name -> (port, index in the port) for a unit's inputs or outputs."""
    ports = unit.inputs if side == "inputs" else unit.outputs_
    return {n: (p.name, k) for p in ports.values() for k, n in enumerate(p.names)}


def _port_connections(system: SspSystem, units: dict[str, Any]) -> list[Connection]:
    grouped: dict[tuple[str, str, str, str], dict[int, tuple[int, str]]] = {}
    for se, sc, ee, ec in system.connections:
        if se not in units or ee not in units:
            raise _bad(system.path, f"connection {se}.{sc} -> {ee}.{ec}: no such component")
        src, dst = _port_of(units[se], "outputs"), _port_of(units[ee], "inputs")
        if sc not in src or ec not in dst:
            raise _bad(system.path, f"connection {se}.{sc} -> {ee}.{ec}: not an output -> input of the FMUs")
        (sp, si), (dp, di) = src[sc], dst[ec]
        grouped.setdefault((se, sp, ee, dp), {})[di] = (si, sc)
    out = []
    for (se, sp, ee, dp), members in grouped.items():
        size = units[ee].inputs[dp].size
        if (
            units[se].outputs_[sp].size != size
            or sorted(members) != list(range(size))
            or any(si != di for di, (si, _) in members.items())
        ):
            raise _bad(
                system.path,
                f"connections {se}.{sp} -> {ee}.{dp}: only whole ports connected component by component are supported",
            )
        out.append(Connection(se, sp, ee, dp))
    return out


def assemble(system: SspSystem, engine_like: bool = False) -> SspAssembly:
    """The units, connections and fixed inputs of an SSP for our master."""
    units: dict[str, Any] = {}
    for comp in system.components:
        causality = {v.name: v.causality for v in FmuCoSimulationUnit(comp.name, comp.fmu).md.modelVariables}
        # SSP 1.0: bound names that match no FMU variable are ignored; inputs become fixed inputs
        params = {k: v for k, v in comp.values.items() if causality.get(k, "input") != "input"}
        unit = SspUnit(comp.name, comp.fmu, parameters=params)
        if engine_like:
            unit.feedthrough, unit.feedthrough_inputs = False, set()
        elif comp.name in system.algebraic:  # refreshed from the newest outputs, never stepped
            unit.stateful = False
        units[comp.name] = unit
    connections = _port_connections(system, units)
    connected = {(c.dst_unit, c.dst_port) for c in connections}
    fixed: dict[tuple[str, str], np.ndarray] = {}
    for comp in system.components:
        unit = units[comp.name]
        starts = {v.name: v.start for v in unit.md.modelVariables}
        first = []  # the inputs the FMU is initialised with: bound values, else its start values
        for port in unit.inputs.values():
            values = [comp.values.get(n, starts.get(n)) for n in port.names]
            if (comp.name, port.name) not in connected:
                if any(v is None for v in values):
                    raise _bad(
                        system.path, f"input {comp.name}.{port.name} is neither connected nor given a value"
                    )
                fixed[(comp.name, port.name)] = np.array([float(str(v)) for v in values])
            first += [0.0 if v is None else float(str(v)) for v in values]
        if first:
            unit.set_inputs(np.array(first))  # before initialize: written in initialisation mode
    return SspAssembly(system, list(units.values()), connections, fixed)


def run_result(
    path: str | Path,
    algorithm: str | None = None,
    step: float | None = None,
    stop_time: float | None = None,
    engine_like: bool = False,
) -> tuple[Any, dict[str, Any]]:
    """Run an SSP archive through our master: the master's ``Result`` and the units by name."""
    system = read(path)
    result = _run(system, _run_settings(system, algorithm, step, stop_time), engine_like)
    return result[0], {u.name: u for u in result[1]}


MONOLITHIC_IN_SSP = "jacobi"
"""What an archive exported from a scene with ``algorithm = "monolithic"`` runs with."""


def _run_settings(
    system: SspSystem, algorithm: str | None, step: float | None, stop_time: float | None
) -> MasterSettings:
    from cosim.master import ALGORITHMS

    s = system.settings
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm '{algorithm}' (expected {', '.join(ALGORITHMS)})")
        if algorithm == "monolithic":
            raise CosimError(
                f"{system.name}: algorithm 'monolithic' integrates model-exchange FMUs as one system; an SSP archive "
                f"holds co-simulation FMUs (expected one of {', '.join(a for a in ALGORITHMS if a != 'monolithic')})"
            )
        s.algorithm = algorithm
    elif s.algorithm == "monolithic":
        # The scene asked for one system (abduction, adduction, hand shaping: their mirror symmetry needs
        # every unit advanced alike).  Co-simulation FMUs cannot be integrated together; Jacobi is the
        # co-simulation algorithm that treats every unit alike (docs/export.md, "cosim run FILE.ssp").
        s.algorithm = MONOLITHIC_IN_SSP
    for name, value in (("step", step), ("stop_time", stop_time)):
        if value is not None:
            if not value > 0:
                raise CosimError(f"{name.replace('_', ' ')} must be positive, got {value} s")
            setattr(s, name, float(value))
    if s.algorithm == "auto":  # co-simulation FMUs are never integrated as one system
        from cosim.master.monolithic import FALLBACK

        s.algorithm = FALLBACK
    s.order = tuple(n for n in s.order if n in {c.name for c in system.components})
    return s


def _run(system: SspSystem, s: MasterSettings, engine_like: bool) -> tuple[Any, list[Any]]:
    from cosim.master import global_tolerance

    if engine_like:  # the engines hold every input over the macro step
        s.extrapolation = 0
    asm = assemble(system, engine_like=engine_like)
    try:
        result = global_tolerance.run(asm.units, asm.connections, s, asm.fixed_inputs, system.monitors)
    finally:
        for unit in asm.units:
            unit.close()
    return result, asm.units


def run(
    path: str | Path,
    algorithm: str | None = None,
    step: float | None = None,
    stop_time: float | None = None,
    engine_like: bool = False,
) -> Any:
    """Run an SSP archive through our master and return the usual run dataset (``cosim run FILE.ssp``).

    ``algorithm``, ``step`` and ``stop_time`` [s] override the archive's settings."""
    from cosim.assembly import builder, results

    system = read(path)
    requested = algorithm if algorithm is not None else system.settings.algorithm
    s = _run_settings(system, algorithm, step, stop_time)
    result, _ = _run(system, s, engine_like)
    s.extrapolation = result.extrapolation  # the default resolved: what ran
    attrs = {
        "scene_name": system.name,
        "scene_source": str(Path(path)),
        "scene_text": system.scene_text,
        "ssp_fmu_kind": system.fmu_kind,
        "ssp_engine_like": int(engine_like),
        "algorithm": s.algorithm,
        "algorithm_requested": requested,
        "macro_step": s.step,
        "stop_time": s.stop_time,
        "versions": builder.versions(),
        "fmu_files": {c.name: c.fmu.name for c in system.components},
        "parameter_values": {c.name: c.values for c in system.components},
        "claim": "",
    }
    attrs.update(s.describe())
    return results.to_dataset(result, attrs, system.report)


__all__ = ["SspAssembly", "SspComponent", "SspSystem", "assemble", "read", "run", "run_result"]
