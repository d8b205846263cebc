"""The finite-size magnetic interaction as a co-simulation unit (docs/physics.md, "Validity of the dipole model"; docs/magnetics.md).

Same ports as the dipole unit of :mod:`cosim.units.magnetics` (the port
specification is taken from it, so the two are interchangeable in a scene):
per element ``e_position`` [m], ``e_axis`` [1], ``e_velocity`` [m/s],
``e_moment`` [A·m²] (and ``e_current`` [A] for coils when the dipole unit
has it), out ``e_force``, ``e_magnetic_force``, ``e_contact_force`` [N],
``e_torque`` [N·m], per pair ``distance_a_b``, ``gap_a_b`` [m].  The contact
law is the dipole unit's.  Forces are exact finite-size forces
(:mod:`cosim_models.finite`) in one of two forms:

* **direct** (:class:`FiniteDirectUnit`): magpylib at every evaluation, i.e.
  at the macro steps of the master (a few ms per pair and evaluation);
* **map** (:class:`FiniteMapUnit`): a precomputed force/torque map over the
  relative poses a scene explores (:func:`build_map`, :func:`explored_box`),
  embedded as a CasADi B-spline interpolant in a CasADi function, so it can
  live inside an FMU or an optimal-control problem.  The map stores the
  finite-minus-dipole *residual* of every unit-moment term, scaled by d⁴
  (force) and d³ (torque); the dipole part is evaluated exactly.  Its
  interpolation error is measured on random poses it was not built from and
  stated (:attr:`PairMap.force_error`, :attr:`PairMap.torque_error`).
  Outside its box the residual is clamped to the box (the dipole part stays
  exact); :func:`coverage` says whether a run left the box.

Coil moments: the unit takes the signed total moment ``e_moment`` (the
number the dipole law uses) and splits it into solenoid ``N S i`` and core
``m - N S i`` with the current recovered from the moment by inverting the
monotonic law of :func:`cosim_models.magnetics.electromagnet_moment`
(:func:`cosim_models.finite.coil_current_from_moment`), so dipole and finite
see the same moments.  An ``e_current`` input, if present, is accepted (port
compatibility) and, in direct mode, only compared with the recovered current
(``diagnostics["max_current_mismatch"]``).

Wiring (``law = "finite"`` in a scene): build the unit with the same
arguments as :func:`~cosim.units.magnetics.magnetics_unit` plus the geometry,
``finite_unit(name, elements, k, c, geometry_from_parameter_sets(psets,
names))`` for direct mode, or with ``maps=build_maps(...)`` for map mode.
"""

from __future__ import annotations

import dataclasses
from itertools import combinations
from typing import Any

import casadi as ca
import numpy as np
from cosim_models import finite as fin
from cosim_models import vec as v
from cosim_models.contact import contact_force
from cosim_models.magnetics import K_DIPOLE
from cosim_models.shapes import shape_contact

from cosim.errors import CosimError
from cosim.units.finite_map import PairMap, build_map, clearance_coordinates, explored_box
from cosim.units.magnetics import CONTACTS, Element, build_function
from cosim.units.native import CasadiUnit
from cosim.units.protocol import Port, Unit, UnitStats, ports_from

Spec = list[tuple[str, int, str]]


# ---------------------------------------------------------------- geometry


def geometry_from_parameter_sets(
    psets: dict[str, Any], names: list[str], loops: int = 20, core_laws: dict[str, str] | None = None
) -> dict[str, fin.Geometry]:
    """Finite geometry of elements from their parameter sets (:class:`cosim.config.params.ParameterSet`).

    ``coil`` sets give :func:`cosim_models.finite.coil_geometry` (turns,
    area, length, diameter, core_volume, core_remanence,
    core_current_scale; ``core_laws[name]`` picks the coil's core law, default ``"paper"``),
    ``permanent_magnet`` sets :func:`cosim_models.finite.magnet_geometry` (diameter, height).
    """
    out: dict[str, fin.Geometry] = {}
    for name in names:
        pset = psets[name]
        if pset.kind == "coil":
            out[name] = fin.coil_geometry(pset.values, loops, (core_laws or {}).get(name, "paper"))
        elif pset.kind == "permanent_magnet":
            out[name] = fin.magnet_geometry(pset.values)
        else:
            raise CosimError(f"element '{name}': no finite geometry for parameter sets of kind '{pset.kind}'")
    return out


def scene_elements(psets: dict[str, Any], names: list[str]) -> list[Element]:
    """The :class:`~cosim.units.magnetics.Element` list of a magnetics part, as the scene assembly builds it."""
    fields = {f.name for f in dataclasses.fields(Element)}
    out = []
    for name in names:
        pset = psets[name]
        kw: dict[str, Any] = {"name": name, "contact_radius": pset.values["contact_radius"]}
        if "turns" in fields:
            kw["turns"] = pset.values["turns"] if pset.kind == "coil" else 0.0
        out.append(Element(**kw))
    return out


def roles(a: str, b: str, geometry: dict[str, fin.Geometry]) -> tuple[str, str]:
    """(source, target) of a pair: a magnet is the target when paired with a coil.

    Only the target is meshed; a small magnet converges much faster than a
    coil's core near contact (at the guidance resting pose, 64 magnet cells
    are within 0.05 % of the converged force, 64 core cells 2 % off).
    """
    if isinstance(geometry[a], fin.MagnetGeometry) and isinstance(geometry[b], fin.CoilGeometry):
        return b, a
    return a, b


# ---------------------------------------------------------------- ports


def _specs(elements: list[Element], contact_stiffness: float, contact_damping: float) -> tuple[Spec, Spec]:
    """The dipole unit's port specs: the finite unit has exactly the same ports."""
    _, in_spec, out_spec = build_function(elements, contact_stiffness, contact_damping)
    return in_spec, out_spec


def _pairs(elements: list[Element]) -> list[tuple[Element, Element]]:
    return list(combinations(elements, 2))


def _check_geometry(elements: list[Element], geometry: dict[str, fin.Geometry]) -> None:
    missing = [e.name for e in elements if e.name not in geometry]
    if missing:
        raise CosimError(f"finite magnetics: no geometry for element(s) {', '.join(missing)}")


def _outputs(
    elements: list[Element],
    out_spec: Spec,
    fmag: dict[str, Any],
    fcon: dict[str, Any],
    torque: dict[str, Any],
    pair_out: dict[str, Any],
) -> list[Any]:
    """Output values in the dipole unit's order."""
    values: dict[str, Any] = dict(pair_out)
    for e in elements:
        values[f"{e.name}_force"] = fmag[e.name] + fcon[e.name]
        values[f"{e.name}_magnetic_force"] = fmag[e.name]
        values[f"{e.name}_contact_force"] = fcon[e.name]
        values[f"{e.name}_torque"] = torque[e.name]
    unknown = [name for name, _, _ in out_spec if name not in values]
    if unknown:
        raise CosimError(f"finite magnetics: dipole unit output(s) {', '.join(unknown)} not provided")
    return [values[name] for name, _, _ in out_spec]


def _to_world(f_local: Any, pose: dict[str, Any]) -> Any:
    return v.add(
        v.scale(f_local[0], pose["e_rho"]),
        v.scale(f_local[1], pose["e_phi"]),
        v.scale(f_local[2], pose["e_z"]),
    )


# ---------------------------------------------------------------- map mode


def map_function(
    elements: list[Element],
    contact_stiffness: float,
    contact_damping: float,
    geometry: dict[str, fin.Geometry],
    maps: dict[tuple[str, str], PairMap],
    contact: str = "sphere",
) -> tuple[ca.Function, Spec, Spec]:
    """The CasADi function of the map-mode unit (same inputs and outputs as the dipole function)."""
    _check_geometry(elements, geometry)
    shapes = shape_functions(elements, contact)
    in_spec, out_spec = _specs(elements, contact_stiffness, contact_damping)
    sym = {name: ca.MX.sym(name, size) for name, size, _ in in_spec}
    fmag: dict[str, Any] = {e.name: ca.MX.zeros(3) for e in elements}
    fcon: dict[str, Any] = {e.name: ca.MX.zeros(3) for e in elements}
    torque: dict[str, Any] = {e.name: ca.MX.zeros(3) for e in elements}
    pair_out: dict[str, Any] = {}
    for a, b in _pairs(elements):
        s, t = roles(a.name, b.name, geometry)
        pmap = maps.get((s, t))
        if pmap is None:
            raise CosimError(f"finite magnetics: no map for the pair {s}-{t} (source-target)")
        ps, pt = sym[f"{s}_position"], sym[f"{t}_position"]
        r = pt - ps
        pose = fin.canonical_pose(r, sym[f"{s}_axis"], sym[f"{t}_axis"])
        lo, hi = ca.DM(list(pmap.box.lo)), ca.DM(list(pmap.box.hi))
        angles = ca.fmin(ca.fmax(ca.vertcat(pose["theta"], pose["u_rho"], pose["u_phi"]), lo[1:]), hi[1:])
        d_touch = pmap.touch(angles)
        c = ca.fmax(pose["d"] - d_touch, 0.0)
        d = d_touch + c
        g = pmap.function(ca.vertcat(ca.fmin(ca.fmax(c, lo[0]), hi[0]), angles))
        q = ca.vertcat(d, pose["theta"], pose["u_rho"], pose["u_phi"])
        ms = [pose["sign_a"] * x for x in fin.part_moments(geometry[s], sym[f"{s}_moment"])]
        mt = [pose["sign_b"] * x for x in fin.part_moments(geometry[t], sym[f"{t}_moment"])]
        fd, td = fin.dipole_terms_local(q)
        gf: Any = ca.MX.zeros(3)
        gt: Any = ca.MX.zeros(3)
        nt = len(mt)
        for j, mj in enumerate(ms):
            for k, mk in enumerate(mt):
                off = (j * nt + k) * 6
                gf = gf + mj * mk * g[off : off + 3]
                gt = gt + mj * mk * g[off + 3 : off + 6]
        mm = sum(ms) * sum(mt)
        f_local = mm * fd + K_DIPOLE * gf / d**4
        t_local = mm * td + K_DIPOLE * gt / d**3
        f_t = _to_world(f_local, pose)
        tau_t = _to_world(t_local, pose)
        fmag[t] += f_t
        fmag[s] -= f_t
        torque[t] += tau_t
        torque[s] += -tau_t - ca.cross(r, f_t)
        shape = shapes.get((a.name, b.name))
        _contact(a, b, sym, fcon, pair_out, contact_stiffness, contact_damping, shape, torque)
    outs = _outputs(elements, out_spec, fmag, fcon, torque, pair_out)
    u = ca.vertcat(*[sym[name] for name, _, _ in in_spec])
    return ca.Function("finite_magnetics", [u], [ca.vertcat(*outs)]), in_spec, out_spec


def shape_functions(elements: list[Element], contact: str) -> dict[tuple[str, str], ca.Function]:
    """Per pair, the shape contact ``(r, dv, axis_a, axis_b) -> (force on b, torque on a, torque on
    b, sd)`` of :mod:`cosim_models.shapes` (``contact = "shape"``; empty for ``"sphere"``)."""
    if contact not in CONTACTS:
        raise CosimError(f"unknown contact model '{contact}' (expected {', '.join(CONTACTS)})")
    if contact == "sphere":
        return {}
    out = {}
    for a, b in _pairs(elements):
        if a.shape is None or b.shape is None:
            raise CosimError("the shape contact needs every element's cylinder (Element.shape)")
        r, dv, ua, ub = (ca.SX.sym(n, 3) for n in ("r", "dv", "ua", "ub"))
        k, c = ca.SX.sym("k"), ca.SX.sym("c")
        force, ta, tb, sd = shape_contact(r, dv, ua, ub, a.shape, b.shape, k, c)
        out[(a.name, b.name)] = ca.Function(
            f"shape_{a.name}_{b.name}", [r, dv, ua, ub, k, c], [force, ta, tb, sd]
        )
    return out


def _contact(
    a: Element,
    b: Element,
    x: dict[str, Any],
    fcon: dict[str, Any],
    pair_out: dict[str, Any],
    stiffness: float,
    damping: float,
    shape: ca.Function | None = None,
    torque: dict[str, Any] | None = None,
) -> None:
    """The dipole unit's contact law and pair outputs, on MX or numpy values ``x``; with a
    ``shape`` function (:func:`shape_functions`) the shape contact, whose torques go to ``torque``."""
    r = x[f"{b.name}_position"] - x[f"{a.name}_position"]
    dv = x[f"{b.name}_velocity"] - x[f"{a.name}_velocity"]
    if shape is not None and torque is not None:
        res = shape(r, dv, x[f"{a.name}_axis"], x[f"{b.name}_axis"], stiffness, damping)
        if not isinstance(r, ca.MX):
            res = [np.asarray(z, dtype=float).ravel() for z in res]
        fc, ta, tb, sd = res
        fcon[b.name] = fcon[b.name] + fc
        fcon[a.name] = fcon[a.name] - fc
        torque[a.name] = torque[a.name] + ta
        torque[b.name] = torque[b.name] + tb
        pair_out[f"distance_{a.name}_{b.name}"] = v.sqrt(v.dot(r, r))
        pair_out[f"gap_{a.name}_{b.name}"] = sd if isinstance(r, ca.MX) else sd[0]
        return
    dist = a.contact_radius + b.contact_radius
    fc = contact_force(r, dv, dist, stiffness, damping)
    fcon[b.name] = fcon[b.name] + fc
    fcon[a.name] = fcon[a.name] - fc
    rn = v.sqrt(v.dot(r, r))
    pair_out[f"distance_{a.name}_{b.name}"] = rn
    pair_out[f"gap_{a.name}_{b.name}"] = rn - dist


class FiniteMapUnit(CasadiUnit):
    """Map-mode finite magnetics: a :class:`~cosim.units.native.CasadiUnit` carrying its maps."""

    def __init__(
        self,
        name: str,
        function: ca.Function,
        inputs: dict[str, Port],
        outputs: dict[str, Port],
        maps: dict[tuple[str, str], PairMap],
    ) -> None:
        super().__init__(name, function, inputs, outputs)
        self.maps = maps


# ---------------------------------------------------------------- direct mode


class FiniteDirectUnit(Unit):
    """Direct finite magnetics: magpylib at every evaluation (algebraic, feedthrough).

    Outputs are recomputed only when the inputs change.  ``diagnostics``:
    ``evaluations``, ``overlaps`` (evaluations with interpenetrating bodies,
    where the exact law is outside the geometry the contact model keeps),
    ``max_current_mismatch`` [A] (recovered vs input coil current).
    """

    feedthrough = True
    stateful = False

    def __init__(
        self,
        name: str,
        elements: list[Element],
        contact_stiffness: float,
        contact_damping: float,
        geometry: dict[str, fin.Geometry],
        mesh: fin.Mesh,
        contact: str = "sphere",
    ) -> None:
        super().__init__(name)
        _check_geometry(elements, geometry)
        self.shapes = shape_functions(elements, contact)
        self.elements = elements
        self.geometry = geometry
        self.mesh = mesh
        self.contact_stiffness = contact_stiffness
        self.contact_damping = contact_damping
        self.in_spec, self.out_spec = _specs(elements, contact_stiffness, contact_damping)
        self.inputs = ports_from(self.in_spec)
        self.outputs_ = ports_from(self.out_spec)
        self._u = np.zeros(self.n_inputs)
        self._last: np.ndarray | None = None
        self._y = np.zeros(self.n_outputs)
        self.diagnostics: dict[str, float] = {}
        self._reset_diagnostics()

    def _reset_diagnostics(self) -> None:
        self.diagnostics = {"evaluations": 0, "overlaps": 0, "max_current_mismatch": 0.0}

    def initialize(self, t0: float) -> None:
        self.stats = UnitStats()
        self._last = None
        self._reset_diagnostics()

    def set_inputs(self, u: np.ndarray) -> None:
        self._u[:] = u

    def step(self, t: float, h: float) -> None:
        self.stats.steps += 1

    def outputs(self) -> np.ndarray:
        if self._last is None or not np.array_equal(self._last, self._u):
            self._y = self.evaluate(self._u)
            self._last = self._u.copy()
            self.stats.rhs_evaluations += 1
        return self._y.copy()

    def save_state(self) -> Any:
        return self._u.copy()

    def restore_state(self, state: Any) -> None:
        self.set_inputs(state)

    def evaluate(self, u: np.ndarray) -> np.ndarray:
        """Outputs for the input vector ``u`` (port order)."""
        x = {name: u[p.slice] for name, p in self.inputs.items()}
        fmag = {e.name: np.zeros(3) for e in self.elements}
        fcon = {e.name: np.zeros(3) for e in self.elements}
        torque = {e.name: np.zeros(3) for e in self.elements}
        pair_out: dict[str, Any] = {}
        for e in self.elements:
            geom = self.geometry[e.name]
            if isinstance(geom, fin.CoilGeometry) and f"{e.name}_current" in x:
                i = float(fin.coil_current_from_moment(float(x[f"{e.name}_moment"][0]), geom))
                mismatch = abs(i - float(x[f"{e.name}_current"][0]))
                self.diagnostics["max_current_mismatch"] = max(
                    self.diagnostics["max_current_mismatch"], mismatch
                )
        for a, b in _pairs(self.elements):
            s, t = roles(a.name, b.name, self.geometry)
            r = x[f"{t}_position"] - x[f"{s}_position"]
            f_t, tau_t, overlapping = pair_world(
                self.geometry[s],
                self.geometry[t],
                r,
                x[f"{s}_axis"],
                x[f"{t}_axis"],
                float(x[f"{s}_moment"][0]),
                float(x[f"{t}_moment"][0]),
                self.mesh,
            )
            self.diagnostics["overlaps"] += int(overlapping)
            fmag[t] += f_t
            fmag[s] -= f_t
            torque[t] += tau_t
            torque[s] += -tau_t - np.cross(r, f_t)
            shape = self.shapes.get((a.name, b.name))
            _contact(a, b, x, fcon, pair_out, self.contact_stiffness, self.contact_damping, shape, torque)
        self.diagnostics["evaluations"] += 1
        outs = _outputs(self.elements, self.out_spec, fmag, fcon, torque, pair_out)
        return np.concatenate([np.atleast_1d(np.asarray(o, dtype=float)).ravel() for o in outs])


def pair_world(
    source: fin.Geometry,
    target: fin.Geometry,
    r: np.ndarray,
    axis_source: np.ndarray,
    axis_target: np.ndarray,
    moment_source: float,
    moment_target: float,
    mesh: fin.Mesh,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Finite force [N] and torque [N·m] on the target (world frame) and whether the bodies overlap.

    ``r = p_target - p_source`` [m]; axes unit vectors; signed moments [A·m²].
    """
    pose = fin.canonical_pose(r.reshape(3, 1), axis_source.reshape(3, 1), axis_target.reshape(3, 1))
    q = np.array([pose["d"], pose["theta"], pose["u_rho"], pose["u_phi"]], dtype=float).reshape(4, 1)
    q_eff, over = fin.admissible(source, target, q)
    F, T = fin.pair_force_torque(
        source,
        target,
        moment_source * float(pose["sign_a"][0]),
        moment_target * float(pose["sign_b"][0]),
        q_eff,
        mesh,
    )
    return _to_world(F[0], pose).ravel(), _to_world(T[0], pose).ravel(), bool(over[0])


# ---------------------------------------------------------------- constructor


def finite_unit(
    name: str,
    elements: list[Element],
    contact_stiffness: float,
    contact_damping: float,
    geometry: dict[str, fin.Geometry],
    mesh: fin.Mesh | None = None,
    maps: dict[tuple[str, str], PairMap] | None = None,
    contact: str = "sphere",
) -> Unit:
    """The finite-size magnetics unit: map mode when ``maps`` are given, else direct mode.

    ``maps`` are keyed by ``(source, target)`` element names as :func:`roles` orders them.
    ``contact``: ``"sphere"`` or ``"shape"`` (the elements' cylinders, :mod:`cosim_models.shapes`).
    """
    if maps is not None:
        f, in_spec, out_spec = map_function(
            elements, contact_stiffness, contact_damping, geometry, maps, contact
        )
        return FiniteMapUnit(name, f, ports_from(in_spec), ports_from(out_spec), maps)
    return FiniteDirectUnit(
        name, elements, contact_stiffness, contact_damping, geometry, mesh or fin.Mesh(), contact
    )


def pair_poses(
    a: str, b: str, geometry: dict[str, fin.Geometry], poses: dict[str, tuple[np.ndarray, np.ndarray]]
) -> np.ndarray:
    """Map coordinates (4, n) of the pair ``a``-``b`` from element poses ``{e: (positions (n, 3), axes (n, 3))}``."""
    s, t = roles(a, b, geometry)
    (ps, us), (pt, ut) = poses[s], poses[t]
    pose = fin.canonical_pose((pt - ps).T, us.T, ut.T)
    return np.array([pose["d"], pose["theta"], pose["u_rho"], pose["u_phi"]], dtype=float)


def build_maps(
    elements: list[Element],
    geometry: dict[str, fin.Geometry],
    poses: dict[str, tuple[np.ndarray, np.ndarray]],
    mesh: fin.Mesh | None = None,
    n: tuple[int, int, int, int] = (12, 8, 6, 6),
    margin: tuple[float, float, float, float] = (0.15, 0.15, 0.15, 0.15),
    kind: str = "bspline",
    validation_points: int = 200,
) -> dict[tuple[str, str], PairMap]:
    """One map per pair over the poses explored (``poses`` as in :func:`pair_poses`, e.g. from a dipole run).

    The box is in clearance coordinates (:func:`clearance_coordinates`):
    poses where the bodies would interpenetrate count as contact.
    """
    maps: dict[tuple[str, str], PairMap] = {}
    for a, b in _pairs(elements):
        s, t = roles(a.name, b.name, geometry)
        qc = clearance_coordinates(geometry[s], geometry[t], pair_poses(a.name, b.name, geometry, poses))
        box = explored_box(qc, n, margin)
        maps[(s, t)] = build_map(geometry[s], geometry[t], box, mesh, kind, validation_points)
    return maps


def coverage(
    maps: dict[tuple[str, str], PairMap], elements: list[Element], poses: dict[str, Any]
) -> dict[str, float]:
    """Fraction of the poses of a run inside each pair's map box (1.0: the run never left it)."""
    out: dict[str, float] = {}
    geometry = {k[0]: m.source for k, m in maps.items()} | {k[1]: m.target for k, m in maps.items()}
    for a, b in _pairs(elements):
        s, t = roles(a.name, b.name, geometry)
        pmap = maps[(s, t)]
        qc = clearance_coordinates(pmap.source, pmap.target, pair_poses(a.name, b.name, geometry, poses))
        out[f"{s}-{t}"] = float(np.mean(pmap.box.contains(qc)))
    return out


def unit_inputs(assembly: Any, result: Any, unit: Unit) -> np.ndarray:
    """The input vectors (n_times, n_inputs) a unit saw in a run, rebuilt from the recorded outputs.

    ``assembly``: :class:`cosim.assembly.builder.Assembly`; ``result``: the master's
    :class:`cosim.master.master.Result`.  Connected inputs come from the recorded
    source outputs, the others from the assembly's fixed inputs.
    """
    n = len(result.time)
    u = np.zeros((n, unit.n_inputs))
    for (uname, port), value in assembly.fixed_inputs.items():
        if uname == unit.name:
            u[:, unit.inputs[port].slice] = np.asarray(value, dtype=float)
    for c in assembly.connections:
        if c.dst_unit == unit.name:
            u[:, unit.inputs[c.dst_port].slice] = result.outputs[f"{c.src_unit}.{c.src_port}"]
    return u


def element_poses(
    unit: Unit, u: np.ndarray, elements: list[Element]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{e: (positions (n, 3), axes (n, 3))}`` from a magnetics unit's input history ``u`` (n, n_inputs)."""
    return {
        e.name: (u[:, unit.inputs[f"{e.name}_position"].slice], u[:, unit.inputs[f"{e.name}_axis"].slice])
        for e in elements
    }
