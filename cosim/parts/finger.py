"""The ``finger`` part: a pneumatic finger chain as a model-exchange FMU.

Scene table: ``pressure`` [Pa], ``base`` [m], ``base_yaw`` [rad], ``axis_local`` (the mounted
element's axis in the tip frame) and ``initial`` (``"equilibrium"``: the static equilibrium
under pressure and gravity with the coil off; ``"straight"``).  The masses of the coils
mounted on it (``mount = "NAME"``) load its tip node.  Its FMU is built from the parameter
file's values with a neutral placement; the scene's placement, gravity and tip load are set
as FMU parameters at instantiation, so none of them rebuilds the FMU.

Report key ``tips = [A, B]``: the two fingertip positions and their distance; the outcome adds
the static equilibrium of a contact-free two-finger end state and its stability.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import xarray as xr
from cosim_models import STANDARD_GRAVITY
from cosim_models import finger as finger_model
from cosim_models.block import Block
from cosim_models.magnetics import coil_moment

from cosim.core.schema import Field
from cosim.errors import CosimError, InputError
from cosim.parts import coil as coil_part
from cosim.parts.base import COMMON, BuildContext, PartType, parameter_schema, series
from cosim.units.native import CasadiUnit

if TYPE_CHECKING:
    from cosim.config.params import ParameterSet

F = Field

SCENE = {
    **COMMON,
    "pressure": F("quantity", "Pa", "nonnegative"),
    "base": F("vector", "m", required=False, default=[0.0, 0.0, 0.0]),
    "base_yaw": F("quantity", "rad", required=False, default=0.0),
    "axis_local": F("vector", "1", required=False, default=[0.0, 0.0, -1.0]),
    "initial": F("str", choices=("equilibrium", "straight"), required=False, default="equilibrium"),
}
PARAMETERS = parameter_schema((finger_model.SEGMENTS, *finger_model.PARAMS))
PRESSURE_ONLY = (0, 0, 0, 0, 0, 0)
"""The finger's inputs after the pressure (tip force and torque) at rest: zero."""


def segments(values: dict[str, float]) -> int:
    """The number of segments of a finger parameter set."""
    return int(round(values["segments"]))


def scene_values(scene: Any, name: str, values: dict[str, float], tip_mass: float) -> dict[str, float]:
    """The finger block's values for part ``name`` of ``scene``: the parameter set's ``values``
    with the scene's placement, gravity, magnet axis and the mounted ``tip_mass`` [kg]."""
    part = scene.parts[name]
    v = dict(values)
    v["tip_mass"] = tip_mass
    for c, val in zip("xyz", part["base"], strict=True):
        v[f"base_{c}"] = val
    v["base_yaw"] = part["base_yaw"]
    for c, val in zip("xyz", scene.scene["gravity"], strict=True):
        v[f"gravity_{c}"] = val
    axis = np.asarray(part["axis_local"], dtype=float)
    norm = float(np.linalg.norm(axis))
    if norm == 0:
        raise InputError(scene.source, f"parts.{name}.axis_local", "expected a non-zero vector")
    for c, val in zip("xyz", axis / norm, strict=True):
        v[f"axis_local_{c}"] = float(val)
    return v


def fmu_block(pset: ParameterSet) -> Block:
    """The finger block an FMU is built from: the parameter file's values and a neutral
    placement (scene values are set as FMU parameters at instantiation, so placing, loading or
    re-parameterising a finger never rebuilds its FMU)."""
    v = dict(pset.file_values)
    v.update(tip_mass=0.0, base_x=0.0, base_y=0.0, base_z=0.0, base_yaw=0.0)
    v.update(gravity_x=0.0, gravity_y=0.0, gravity_z=-STANDARD_GRAVITY)
    v.update(axis_local_x=0.0, axis_local_y=0.0, axis_local_z=-1.0)
    return finger_model.block(v, segments(v))


def equilibrium(block: Block, n: int, pressure: float) -> np.ndarray:
    """Static equilibrium states (angles, zero rates) at ``pressure`` [Pa], no external load."""
    static = finger_model.static_function(n)
    q = ca.SX.sym("q", 2 * n)
    u = ca.DM([pressure, *PRESSURE_ONLY])
    p = ca.DM(block.p0)
    residual = ca.Function("r", [q], [static(q, u, p)])
    solver = ca.rootfinder(
        "eq", "newton", residual, {"abstol": 1e-13, "max_iter": 100, "error_on_fail": True}
    )
    names = block.names("params")
    q_rest = np.concatenate([np.full(n, block.p0[names.index("bend_per_pressure")] * pressure), np.zeros(n)])
    try:
        q0 = np.asarray(solver(q_rest)).reshape(-1)
    except RuntimeError as exc:
        raise CosimError(f"finger equilibrium at {pressure:g} Pa not found: {exc}") from None
    return np.concatenate([q0, np.zeros(2 * n)])


MODE_FD_STEP = 1e-7
"""Central-difference step of :func:`modes` [rad, rad/s]: the relative Jacobian error is ~1e-10."""


_MODES: dict[tuple[Any, ...], np.ndarray] = {}
_MODES_KEPT = 256
"""Most finger blocks whose modes :func:`modes` keeps (a study varies them; each is 4 n numbers)."""


def modes(block: Block, pressure: float) -> np.ndarray:
    """Eigenvalues [1/s], shape ``(4 n,)``, of the finger's linearised dynamics: the Jacobian
    ``d(xdot)/dx`` of ``block`` (a scene block, see :func:`scene_values`) at its state ``block.x0``
    under ``pressure`` [Pa] and no tip load, by central differences (about 15 ms for 8 segments;
    cached per block values, so once per scene and process)."""
    key = (block.name, block.p0, block.x0, float(pressure))
    if key not in _MODES:
        u, p = ca.DM([pressure, *PRESSURE_ONLY]), ca.DM(block.p0)
        x0 = np.asarray(block.x0, dtype=float)
        jac = np.empty((x0.size, x0.size))
        for i in range(x0.size):
            e = np.zeros(x0.size)
            e[i] = MODE_FD_STEP
            plus, minus = block.function(x0 + e, u, p)[0], block.function(x0 - e, u, p)[0]
            jac[:, i] = (np.asarray(plus) - np.asarray(minus)).reshape(-1) / (2 * MODE_FD_STEP)
        if len(_MODES) >= _MODES_KEPT:
            _MODES.clear()
        _MODES[key] = np.linalg.eigvals(jac)
    return _MODES[key].copy()


def build(ctx: BuildContext, name: str, part: dict[str, Any]) -> None:
    """The finger FMU unit, its fixed pressure input and the tip pose of its mounted coils."""
    pset = ctx.psets[name]
    n = segments(pset.values)
    mounted = [c for c, cp in ctx.scene.parts.items() if cp["type"] == "coil" and cp["mount"] == name]
    tip_mass = sum(ctx.psets[c].values["mass"] for c in mounted)
    block = finger_model.block(scene_values(ctx.scene, name, pset.values, tip_mass), n)
    if part["initial"] == "equilibrium":
        x0 = equilibrium(block, n, part["pressure"])
    else:
        x0 = np.zeros(4 * n)
    _, y0 = block.function(x0, ca.DM([part["pressure"], *PRESSURE_ONLY]), ca.DM(block.p0))
    y0 = np.asarray(y0).reshape(-1)
    tip, tip_axis = y0[0:3], y0[3:6]
    for c in mounted:
        ctx.pose[c] = (tip, tip_axis)
    ctx.initial[name] = {"tip_position": tip.tolist(), "tip_axis": tip_axis.tolist()}
    ctx.fmu_unit(name, block, fmu_block(pset), x0)
    ctx.fixed[(name, "pressure")] = np.array([part["pressure"]])


def report(
    result: Any,
    tips: list[str],
    spec: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """``tips = [A, B]``: both fingertip element positions and their distance [m]."""
    a, b = tips
    out = result.outputs
    pa, pb = out[f"{a}.tip_position"], out[f"{b}.tip_position"]
    for finger, pos in ((a, pa), (b, pb)):
        data_vars[f"{finger}_tip_position"] = series(pos, "m", f"{finger} fingertip element position")
    dist = np.linalg.norm(pb - pa, axis=1)
    data_vars["tip_distance"] = (
        ("time",),
        dist,
        {"units": "m", "long_name": "distance between the fingertip elements"},
    )
    scalars["initial_tip_distance"] = (float(dist[0]), "m", "tip distance at the start")
    scalars["final_tip_distance"] = (float(dist[-1]), "m", "tip distance at the end of the run")


def outcome(assembly: Any, ds: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """The tip distance at start and end; for a contact-free end state, the static equilibrium."""
    if not assembly.scene.report or not assembly.scene.report["tips"]:
        return ds, []
    d0, d1 = float(ds["initial_tip_distance"]), float(ds["final_tip_distance"])
    lines = [f"tip distance {d0 * 1e2:.2f} cm -> {d1 * 1e2:.2f} cm"]
    if not np.isfinite(float(ds.get("contact_time", np.nan))):  # a contact-free end state
        lines += _pair_statics(assembly, ds)
    return ds, lines


def _pair_statics(assembly: Any, ds: xr.Dataset) -> list[str]:
    """Static equilibrium of a two-finger scene and whether it is stable (paper §V)."""
    finger = assembly.scene.report["tips"][0]
    k_lat = assembly.parameter_sets[finger].values["k_lat"]
    try:
        st = equilibrium_stability(assembly, k_lat)
    except CosimError as exc:
        return [f"static equilibrium not found ({exc})"]
    ds["static_tip_distance"] = (
        (),
        st["tip_distance"],
        {"units": "m", "long_name": "tip distance at the static equilibrium"},
    )
    ds["min_stiffness_eigenvalue"] = (
        (),
        st["min_stiffness_eigenvalue"],
        {"units": "N.m/rad", "long_name": "smallest eigenvalue of the static stiffness (negative: unstable)"},
    )
    stable = st["min_stiffness_eigenvalue"] > 0
    line = f"static equilibrium at {st['tip_distance'] * 1e2:.2f} cm is " + (
        "stable"
        if stable
        else f"UNSTABLE (stiffness eigenvalue {st['min_stiffness_eigenvalue']:.3g} N.m/rad)"
    )
    if not stable:
        line += ": any asymmetry grows and the fingers end in adduction (the paper's §V warning)"
    return [line]


def pair_equilibrium(assembly: Any, k_lat: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Static tip distance [m], joint angles [rad] and symmetrised stiffness matrix [N·m/rad]
    of a two-finger scene (an :class:`~cosim.assembly.builder.Assembly` whose ``[report]`` names the
    fingers as ``tips``) with lateral stiffness ``k_lat`` [N·m/rad]: both coils at their steady
    currents, the dipole forces and torques of the scene's own magnetic block."""
    sc = assembly.scene
    assert sc.report is not None
    fingers = list(sc.report["tips"])
    coils = {
        f: next(c for c, p in sc.parts.items() if p["type"] == "coil" and p["mount"] == f) for f in fingers
    }
    mag = next(
        u
        for u in assembly.units
        if isinstance(u, CasadiUnit) and sc.parts.get(u.name, {}).get("type") == "magnetics"
    )
    others = sorted({n.rsplit("_", 1)[0] for n in mag.inputs} - set(coils.values()))
    if others:  # the static problem has the two fingers' coils only
        raise CosimError(
            f"the magnetic block has elements besides the two fingers' coils: {', '.join(others)}"
        )
    qs, residuals, tips = [], [], []
    syms: dict[str, Any] = {}
    for f in fingers:
        block = assembly.blocks[f]
        n = segments(assembly.parameter_sets[f].values)
        p = np.array(block.p0, dtype=float)
        p[block.names("params").index("k_lat")] = k_lat
        q = ca.MX.sym(f"q_{f}", 2 * n)
        _, y = block.function(ca.vertcat(q, ca.MX.zeros(2 * n)), ca.MX.zeros(7), ca.DM(p))
        syms[f] = (q, y, p, n)
        qs.append(q)
    inputs = []
    for name in mag.inputs:
        elem, what = name.rsplit("_", 1)
        finger = next(f for f in fingers if coils[f] == elem)
        q, y, p, n = syms[finger]
        cv = assembly.parameter_sets[elem].values
        i_ss = coil_part.steady_current(sc.parts[elem], cv)
        if what == "position":
            inputs.append(y[0:3])
        elif what == "axis":
            inputs.append(y[3:6])
        elif what == "velocity":
            inputs.append(ca.MX.zeros(3))
        elif what == "moment":
            inputs.append(coil_moment(i_ss, cv, sc.parts[elem].get("core_law", "paper")))
        elif what == "current":
            inputs.append(i_ss)
        else:  # pragma: no cover - port list is fixed by magnetic_block
            raise CosimError(f"unexpected magnetic port {name}")
    outs = mag.function(ca.vertcat(*[x if isinstance(x, ca.MX) else ca.MX(x) for x in inputs]))
    offsets = mag.outputs_
    for f in fingers:
        q, y, p, n = syms[f]
        force = outs[offsets[f"{coils[f]}_force"].slice]
        torque = outs[offsets[f"{coils[f]}_torque"].slice]
        pressure = sc.parts[f]["pressure"]
        static = finger_model.static_function(n)
        residuals.append(static(q, ca.vertcat(pressure, force, torque), ca.DM(p)))
        tips.append(y[0:3])
    x = ca.vertcat(*qs)
    g = ca.Function("g", [x], [ca.vertcat(*residuals)])
    solver = ca.rootfinder("abd", "newton", g, {"abstol": 1e-12, "max_iter": 200, "error_on_fail": True})
    x0 = np.concatenate([np.asarray(assembly.blocks[f].x0[: 2 * syms[f][3]]) for f in fingers])
    try:
        sol = np.asarray(solver(x0)).reshape(-1)
    except RuntimeError as exc:
        raise CosimError(f"abduction equilibrium not found for k_lat = {k_lat:g} N.m/rad: {exc}") from None
    dist = ca.Function("d", [x], [ca.norm_2(tips[1] - tips[0])])
    jac = ca.Function("J", [x], [ca.jacobian(g(x), x)])
    stiffness = -np.asarray(jac(sol).full())  # K = -d(residual)/dq: positive definite iff stable
    return float(dist(sol)), sol, 0.5 * (stiffness + stiffness.T)


def equilibrium_stability(assembly: Any, k_lat: float) -> dict[str, float]:
    """Tip distance [m] and the smallest eigenvalue [N·m/rad] of the static stiffness
    (the negative Jacobian of the static residual, symmetrised) at the equilibrium.
    A negative eigenvalue means the equilibrium is unstable."""
    d, _, stiffness = pair_equilibrium(assembly, k_lat)
    eig = np.linalg.eigvalsh(stiffness)
    return {
        "tip_distance": d,
        "min_stiffness_eigenvalue": float(eig[0]),
        "max_stiffness_eigenvalue": float(eig[-1]),
    }


PART = PartType(
    name="finger",
    description="a pneumatic finger chain (model-exchange FMU)",
    scene=SCENE,
    parameters=PARAMETERS,
    build=build,
    stage=0,
    report_key="tips",
    report_field=F("list", required=False, default=[], doc="two finger parts: tip_distance"),
    report=report,
    outcome=outcome,
)
