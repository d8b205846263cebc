"""The ``held_object`` part: a free sphere held by fingertips, perturbed by a force pulse (an FMU).

Scene table: ``contacts`` (the finger parts whose fingertips touch it, in order: fingertip
``K`` is ``contacts[K-1]``), ``position`` [m] (its initial centre, at rest), ``magnet`` (the
permanent_magnet part it carries, ``mount = "NAME"``; default none) at ``magnet_offset`` [m]
from its centre, the force pulse (``pulse_amplitude`` [N], ``pulse_direction``,
``pulse_start`` [s], ``pulse_duration`` [s], ``pulse_rise`` [s]) and the survival criterion
``hold_tolerance`` [m].  Physics: :mod:`cosim_models.held_object`.

The part expands (:data:`cosim.parts.base.Expand`) into its contact part ``NAME_contact``
(type ``grasp_contact``: the algebraic fingertip contacts, a native unit) and the connections
between the object, the contacts and the fingers: the object's ``position`` / ``velocity`` to
the contacts, their total ``object_force`` to the object's ``contact_force``, each finger's
``tip_position`` and ``tip_velocity`` to ``contactK_position`` / ``contactK_velocity``, and
``contactK_force`` / ``contactK_torque`` to the finger's ``force`` / ``torque``.  A finger
whose tip also carries a magnetic element (a coil mounted on it) is listed in ``tip_loads``:
the scene connects the magnetic block's force and torque on that element to
``NAME_contact.contactK_load_force`` / ``contactK_load_torque``, and the contact block hands the
finger the sum (otherwise those inputs are fixed at zero).
Without a ``magnet`` its external ``force`` input is fixed at zero; with one the scene connects
the magnetic block's force on that magnet to ``NAME.force``.

Report key ``held_object = "NAME"``: ``object_displacement`` (from the held pose, the centre at
``pulse_start``), ``contact_normal_force`` (per fingertip) and the scalars
``final_displacement`` [m] and ``survived`` (1: the object ends within ``hold_tolerance`` of
the held pose and touches the hand, a fingertip or the palm; 0: the grasp was lost).
:func:`cosim.analysis.grasp.largest_pulse` bisects the amplitude the grasp survives.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr
from cosim_models import STANDARD_GRAVITY
from cosim_models import held_object as model

from cosim.core.schema import Field
from cosim.errors import InputError
from cosim.parts.base import COMMON, BuildContext, Expansion, PartType, parameter_schema, series, unit_vector
from cosim.units.native import CasadiUnit
from cosim.units.protocol import ports_from

if TYPE_CHECKING:
    from cosim_models.block import Block

    from cosim.config.params import ParameterSet

F = Field

SCENE = {
    **COMMON,
    "contacts": F("list", doc="the finger parts whose fingertips hold the object"),
    "position": F("vector", "m", doc="initial centre of the object (at rest)"),
    "magnet": F("str", required=False, default="", doc="the permanent_magnet part it carries"),
    "palm": F("str", required=False, default="", doc="the hand part whose palmar face it may touch"),
    "tip_loads": F(
        "list",
        required=False,
        default=[],
        doc="contacts whose fingertip also takes a force (a coil it carries)",
    ),
    "magnet_offset": F("vector", "m", required=False, default=[0.0, 0.0, 0.0]),
    "pulse_amplitude": F("quantity", "N", "nonnegative", required=False, default=0.0),
    "pulse_direction": F("vector", "1", required=False, default=[0.0, 0.0, -1.0]),
    "pulse_start": F("quantity", "s", "nonnegative", required=False, default=0.0),
    "pulse_duration": F("quantity", "s", "nonnegative", required=False, default=0.0),
    "pulse_rise": F("quantity", "s", "positive", required=False, default=1e-3),
    "hold_tolerance": F(
        "quantity",
        "m",
        "positive",
        required=False,
        default=5e-3,
        doc="survival: final displacement below this",
    ),
}
PARAMETERS = parameter_schema(model.PARAMS)


def check(source: str, name: str, part: dict[str, Any], parts: dict[str, dict[str, Any]], load: Any) -> None:
    """``contacts`` are distinct finger parts; ``palm`` a hand part; ``magnet`` a permanent_magnet
    part mounted on it."""
    key = f"parts.{name}"
    if not part["contacts"] or len(set(part["contacts"])) != len(part["contacts"]):
        raise InputError(source, f"{key}.contacts", "expected distinct finger part names (at least one)")
    for c in part["contacts"]:
        if c not in parts or parts[c]["type"] != "finger":
            raise InputError(source, f"{key}.contacts", f"'{c}' is not a finger part")
    extra = sorted(set(part["tip_loads"]) - set(part["contacts"]))
    if extra:
        raise InputError(source, f"{key}.tip_loads", f"'{extra[0]}' is not one of the contacts")
    palm = part["palm"]
    if palm and (palm not in parts or parts[palm]["type"] != "hand"):
        raise InputError(source, f"{key}.palm", "expected a hand part")
    m = part["magnet"]
    if m and (m not in parts or parts[m]["type"] != "permanent_magnet" or parts[m]["mount"] != name):
        raise InputError(source, f"{key}.magnet", f"expected a permanent_magnet part with mount = '{name}'")


def expand(source: str, name: str, part: dict[str, Any]) -> Expansion:
    """The contact part ``NAME_contact`` and its connections (module docstring)."""
    contact = f"{name}_contact"
    connections = [
        (f"{name}.position", f"{contact}.object_position"),
        (f"{name}.velocity", f"{contact}.object_velocity"),
        (f"{contact}.object_force", f"{name}.contact_force"),
    ]
    for k, finger in enumerate(part["contacts"], start=1):
        connections += [
            (f"{finger}.tip_position", f"{contact}.contact{k}_position"),
            (f"{finger}.tip_velocity", f"{contact}.contact{k}_velocity"),
            (f"{contact}.contact{k}_force", f"{finger}.force"),
            (f"{contact}.contact{k}_torque", f"{finger}.torque"),
        ]
    table = {
        "type": "grasp_contact",
        "object": name,
        "contacts": list(part["contacts"]),
        "palm": part["palm"],
        "tip_loads": list(part["tip_loads"]),
    }
    return {contact: table}, connections


def scene_parameters(source: str, name: str, part: dict[str, Any], gravity: Any) -> dict[str, float]:
    """The FMU's scene parameters from a ``held_object`` table and the scene's ``gravity`` [m/s2]."""
    direction = unit_vector(source, f"parts.{name}.pulse_direction", part["pulse_direction"])
    v: dict[str, float] = {}
    for c, g, d, o in zip("xyz", gravity, direction, part["magnet_offset"], strict=True):
        v[f"gravity_{c}"], v[f"pulse_direction_{c}"], v[f"magnet_offset_{c}"] = float(g), float(d), float(o)
    for k in ("pulse_amplitude", "pulse_start", "pulse_duration", "pulse_rise"):
        v[k] = float(part[k])
    return v


NEUTRAL = scene_parameters(
    "held_object defaults",
    "object",
    {k: f.default for k, f in SCENE.items() if not f.required},
    (0.0, 0.0, -STANDARD_GRAVITY),
)
"""Start values of the scene parameters in the FMU: the scene table's defaults and standard
gravity (the scene's are set at instantiation)."""


def fmu_block(pset: ParameterSet) -> Block:
    """The block the object's FMU is built from: the file's values, neutral scene values (the
    scene's placement, gravity and pulse are set at instantiation and never rebuild it)."""
    return model.block({**pset.file_values, **NEUTRAL}, (0.0, 0.0, 0.0))


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The object's FMU unit; the pose of the magnet it carries."""
    pos = tuple(float(c) for c in part["position"])
    block = model.block(
        {**ctx.psets[name].values, **scene_parameters(ctx.src, name, part, ctx.scene.scene["gravity"])}, pos
    )
    ctx.fmu_unit(name, block, fmu_block(ctx.psets[name]), np.asarray(block.x0))
    centre = np.asarray(pos)
    if part["magnet"]:
        ctx.pose[part["magnet"]] = (centre + np.asarray(part["magnet_offset"]), np.array([0.0, 0.0, 1.0]))
    else:
        ctx.fixed[(name, "force")] = np.zeros(3)
    ctx.initial[name] = {"position": centre.tolist()}


def _held_index(time: np.ndarray, start: float) -> int:
    """The last sample at or before the pulse start (the held pose)."""
    return max(int(np.searchsorted(time, start, side="right")) - 1, 0)


def report(
    result: Any,
    obj: str,
    spec: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """``held_object = "NAME"``: displacement from the held pose, normal forces, survival."""
    out = result.outputs
    pos = out[f"{obj}.position"]
    contact = f"{obj}_contact"
    count = sum(1 for k in out if k.startswith(f"{contact}.contact") and k.endswith("_normal_force"))
    normals = np.column_stack([out[f"{contact}.contact{k}_normal_force"][:, 0] for k in range(1, count + 1)])
    held = _held_index(np.asarray(result.time), float(out[f"{obj}.held_time"][0, 0]))
    disp = np.linalg.norm(pos - pos[held], axis=1)
    data_vars["object_displacement"] = (
        ("time",),
        disp,
        {"units": "m", "long_name": "object displacement from its held pose (the centre at the pulse start)"},
    )
    data_vars["contact_normal_force"] = series(normals, "N", "normal force at each fingertip")
    scalars["final_displacement"] = (float(disp[-1]), "m", "displacement from the held pose at the end")
    scalars["held_normal_force"] = (
        float(normals[held].sum()),
        "N",
        "sum of the normal forces at the held pose",
    )
    palm = out[f"{contact}.palm_normal_force"][:, 0]
    scalars["final_normal_force"] = (
        float(normals[-1].sum()),
        "N",
        "sum of the fingertip normal forces at the end",
    )
    scalars["final_palm_force"] = (float(palm[-1]), "N", "normal force of the palm at the end")


def verdict(ds: xr.Dataset, tolerance: float) -> bool:
    """Did the grasp survive: final displacement below ``tolerance`` [m], the object touching
    the hand (a fingertip or the palm)."""
    touching = float(ds["final_normal_force"]) + float(ds["final_palm_force"]) > 0.0
    return bool(float(ds["final_displacement"]) < tolerance and touching)


def outcome(assembly: Any, ds: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """Whether the grasp survived the scene's pulse."""
    obj = assembly.scene.report.get("held_object") if assembly.scene.report else None
    if not obj:
        return ds, []
    part = assembly.scene.parts[obj]
    ok = verdict(ds, part["hold_tolerance"])
    ds["survived"] = ((), int(ok), {"units": "1", "long_name": "1: the grasp survived the pulse"})
    pulse = (
        f"pulse {part['pulse_amplitude']:.3g} N for {part['pulse_duration'] * 1e3:.3g} ms"
        if part["pulse_amplitude"] > 0
        else "no pulse"
    )
    return ds, [
        f"{pulse}: grasp {'held' if ok else 'LOST'} (displacement {float(ds['final_displacement']) * 1e3:.2f} mm, "
        f"tolerance {part['hold_tolerance'] * 1e3:.3g} mm; fingertip normal forces "
        f"{float(ds['held_normal_force']):.3g} N held, {float(ds['final_normal_force']):.3g} N at the end, "
        f"palm {float(ds['final_palm_force']):.3g} N)"
    ]


def _contact_check(
    source: str, name: str, part: dict[str, Any], parts: dict[str, dict[str, Any]], load: Any
) -> None:
    obj = part["object"]
    if obj not in parts or parts[obj]["type"] != "held_object":
        raise InputError(source, f"parts.{name}.object", f"'{obj}' is not a held_object part")


def build_contact(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The algebraic contact unit, with its object's contact parameters."""
    n = len(part["contacts"])
    inputs, outputs = model.contact_ports(n)
    palm = None
    if part["palm"]:
        if part["palm"] not in ctx.pose or ctx.scene.parts[part["palm"]]["type"] != "hand":
            raise InputError(ctx.src, f"parts.{part['object']}.palm", "expected a hand part")
        palm = ctx.pose[part["palm"]]
    function = model.contact_function(ctx.psets[part["object"]].values, n, palm)
    ctx.units.append(CasadiUnit(name, function, ports_from(inputs), ports_from(outputs)))
    for k, finger in enumerate(part["contacts"], start=1):
        if finger not in part["tip_loads"]:  # no other load: the scene does not connect these
            ctx.fixed[(name, f"contact{k}_load_force")] = np.zeros(3)
            ctx.fixed[(name, f"contact{k}_load_torque")] = np.zeros(3)


CONTACT_PART = PartType(
    name="grasp_contact",
    description="the fingertip contacts of a held_object (native algebraic unit; added by the held_object)",
    scene={
        "type": F("str"),
        "object": F("str"),
        "contacts": F("list"),
        "palm": F("str", required=False, default=""),
        "tip_loads": F("list", required=False, default=[]),
    },
    build=build_contact,
    stage=2,
    check=_contact_check,
)
"""The contact block a ``held_object`` expands into (``NAME_contact``); a scene does not write it."""

PART = PartType(
    name="held_object",
    description="a free sphere held by fingertips: contact, friction, a force pulse (model-exchange FMU)",
    scene=SCENE,
    parameters=PARAMETERS,
    build=build,
    stage=2,
    check=check,
    report_key="held_object",
    report_field=F("str", required=False, default="", doc="the held_object part: displacement, survival"),
    report=report,
    outcome=outcome,
    expand=expand,
)
