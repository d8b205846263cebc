"""``modelDescription.xml`` of an exported FMU (FMI 3.0 CS, FMI 2.0 CS, FMI 2.0 ME).

The value references follow ``templates/cosim_core.h``: ``time`` (0), the states, the inputs,
the parameters, the initial states ``<state>_start``, the outputs, the derivatives
``der(<state>)`` and three integrator statistics.  Every variable carries its unit, with a
``<UnitDefinitions>`` entry (:func:`cosim.assembly.fmi_units.unit_definitions`); start
values are written with ``repr`` (exact doubles).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import UTC, datetime

from cosim.assembly import fmi_units

STATS = (
    ("cosim_internal_steps", "accepted internal Radau steps since instantiation"),
    ("cosim_rejected_steps", "rejected internal Radau steps (error test or Newton failure)"),
    ("cosim_rhs_evaluations", "evaluations of the right-hand side (Jacobian columns included)"),
)


@dataclass(frozen=True)
class Variable:
    """One scalar Float64 variable of an exported FMU."""

    name: str
    vr: int
    kind: str  # time, state, input, parameter, start, output, derivative, stat
    unit: str = ""
    description: str = ""
    start: float | None = None
    tunable: bool = False
    of_state: int = -1  # derivatives: the value reference of the state


@dataclass(frozen=True)
class Description:
    """What the XML needs beside the variables."""

    model_name: str
    model_identifier: str
    token: str
    description: str
    stop_time: float
    step: float
    rtol: float
    variables: tuple[Variable, ...]
    output_deps: dict[int, tuple[int, ...]]  # output vr -> input vrs it depends on directly
    output_state_deps: dict[int, tuple[int, ...]]  # output vr -> state vrs (ME)
    derivative_deps: dict[int, tuple[int, ...]]  # derivative vr -> input and state vrs (ME)


def _fmt(value: float) -> str:
    return repr(float(value))


def _units_and_experiment(root: ET.Element, d: Description) -> None:
    """Append the ``UnitDefinitions`` (if any unit) and ``DefaultExperiment`` elements to ``root``."""
    defs = fmi_units.unit_definitions(v.unit for v in d.variables)
    if defs is not None:
        root.append(defs)
    ET.SubElement(
        root,
        "DefaultExperiment",
        {
            "startTime": "0.0",
            "stopTime": _fmt(d.stop_time),
            "tolerance": _fmt(d.rtol),
            "stepSize": _fmt(d.step),
        },
    )


def _attributes(v: Variable, version: str, me: bool) -> tuple[dict[str, str], dict[str, str]]:
    """(ScalarVariable / Float64 attributes, type attributes) of ``v`` for FMI ``version``."""
    common: dict[str, str] = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        common["description"] = v.description
    typed: dict[str, str] = {}
    if v.unit:
        typed["unit"] = v.unit
    if v.kind == "time":
        common |= {"causality": "independent", "variability": "continuous"}
    elif v.kind == "input":
        common |= {"causality": "input", "variability": "continuous"}
    elif v.kind in ("parameter", "start"):
        var = "tunable" if v.tunable else "fixed"
        common |= {"causality": "parameter", "variability": var, "initial": "exact"}
    elif v.kind == "output":
        common |= {"causality": "output", "variability": "continuous", "initial": "calculated"}
    elif v.kind == "stat":
        common |= {"causality": "local", "variability": "discrete" if version == "3.0" else "continuous"}
        common["initial"] = "calculated"
    else:  # state, derivative
        common |= {"causality": "local", "variability": "continuous", "initial": "calculated"}
    if v.start is not None and v.kind in ("input", "parameter", "start"):
        typed["start"] = _fmt(v.start)
    if me and v.kind == "derivative":
        typed["derivative"] = str(v.of_state)
    return common, typed


def _fmi3(d: Description) -> ET.Element:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": d.model_name,
            "description": d.description,
            "instantiationToken": d.token,
            "generationTool": "cosim.export",
            "generationDateAndTime": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "variableNamingConvention": "flat",
        },
    )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": d.model_identifier,
            "canHandleVariableCommunicationStepSize": "true",
            "canGetAndSetFMUState": "true",
            "canSerializeFMUState": "true",
            "providesDirectionalDerivatives": "true",
            "hasEventMode": "false",
        },
    )
    _units_and_experiment(root, d)
    mv = ET.SubElement(root, "ModelVariables")
    for v in d.variables:
        common, typed = _attributes(v, "3.0", me=False)
        ET.SubElement(mv, "Float64", common | typed)
    ms = ET.SubElement(root, "ModelStructure")
    for v in d.variables:
        if v.kind == "output":
            deps = " ".join(str(k) for k in d.output_deps.get(v.vr, ()))
            ET.SubElement(ms, "Output", {"valueReference": str(v.vr), "dependencies": deps})
    for v in d.variables:
        if v.kind == "output":
            ET.SubElement(ms, "InitialUnknown", {"valueReference": str(v.vr)})
    return root


def _fmi2(d: Description, me: bool) -> ET.Element:
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": d.model_name,
            "description": d.description,
            "guid": d.token,
            "generationTool": "cosim.export",
            "generationDateAndTime": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    caps = {
        "modelIdentifier": d.model_identifier,
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "true",
        "canNotUseMemoryManagementFunctions": "true",
    }
    if me:
        ET.SubElement(root, "ModelExchange", caps | {"completedIntegratorStepNotNeeded": "true"})
    else:
        ET.SubElement(root, "CoSimulation", caps | {"canHandleVariableCommunicationStepSize": "true"})
    _units_and_experiment(root, d)
    mv = ET.SubElement(root, "ModelVariables")
    index = {}  # vr -> 1-based index of the ScalarVariable
    for k, v in enumerate(d.variables, start=1):
        index[v.vr] = k
        common, typed = _attributes(v, "2.0", me)
        if "derivative" in typed:
            typed["derivative"] = str(index[v.of_state])
        sv = ET.SubElement(mv, "ScalarVariable", common)
        ET.SubElement(sv, "Real", typed)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    for v in d.variables:
        if v.kind == "output":
            deps = list(d.output_deps.get(v.vr, ()))
            if me:
                deps += list(d.output_state_deps.get(v.vr, ()))
            ET.SubElement(
                outs,
                "Unknown",
                {"index": str(index[v.vr]), "dependencies": " ".join(str(index[x]) for x in sorted(deps))},
            )
    if me and any(v.kind == "derivative" for v in d.variables):
        ders = ET.SubElement(ms, "Derivatives")
        for v in d.variables:
            if v.kind == "derivative":
                deps = sorted(index[x] for x in d.derivative_deps.get(v.vr, ()))
                ET.SubElement(
                    ders, "Unknown", {"index": str(index[v.vr]), "dependencies": " ".join(map(str, deps))}
                )
    init = ET.SubElement(ms, "InitialUnknowns")
    kinds = ("output", "state", "derivative") if me else ("output",)
    for v in sorted((v for v in d.variables if v.kind in kinds), key=lambda v: index[v.vr]):
        ET.SubElement(init, "Unknown", {"index": str(index[v.vr])})
    return root


def write(d: Description, kind: str) -> bytes:
    """The XML text of ``d`` for ``kind`` (``cs3``, ``cs2`` or ``me2``)."""
    root = _fmi3(d) if kind == "cs3" else _fmi2(d, me=kind == "me2")
    tree = ET.ElementTree(root)
    ET.indent(tree)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
