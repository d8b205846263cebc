"""The magnetic interaction as a native co-simulation unit (docs/physics.md, "Magnetic interaction unit").

For the elements ``e`` of a scene (coils and permanent magnets) the unit takes
``e_position`` [m], ``e_axis`` [1], ``e_velocity`` [m/s] and ``e_moment``
[A·m²] and returns, for every element, the pairwise-summed magnetic force
``e_magnetic_force`` [N] and torque ``e_torque`` [N·m], the contact force
``e_contact_force`` [N] and their sum ``e_force`` [N]; for every pair
``a, b`` the centre distance ``distance_a_b`` [m] and the ``gap_a_b`` [m]
(distance minus contact distance, 0 at contact).  Each pair force is
computed once and applied with opposite signs, so Newton's third law holds
to the last bit.

Force laws (``law``):

* ``dipole``: point dipoles (paper eqs. 3-5) between every pair;
* ``ucore``: the paper's U-core magnetic-circuit law (§III-B) between a coil
  and a soft-magnetic plate: ``F = μ0 N² i² A_g / (4 l_g²)`` along the line
  of centres, with the magnetic gap ``l_g = max(gap, 0) + min_gap``.  It needs each
  coil's current: every coil element has an input ``e_current`` [A] (unused
  by the dipole law, present so that a scene can switch laws).  ``min_gap``
  [m] is the residual air gap at contact (the law diverges at ``l_g = 0``);
  no torque.  Pairs of two coils are not covered by this law.

Contact models (``contact``): ``sphere`` (default) acts on the centre distance with the
elements' contact radii; ``shape`` acts on the signed distance of the elements' real cylinders
(:mod:`cosim_models.shapes`), along the contact normal at the contact point, so it adds a
torque to ``e_torque``; ``gap_a_b`` is then the signed distance (0 at contact).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import casadi as ca
from cosim_models import vec as v
from cosim_models.contact import contact_force
from cosim_models.magnetics import dipole_field, dipole_force, ucore_force
from cosim_models.shapes import Cylinder, shape_contact

from cosim.errors import CosimError
from cosim.units.native import CasadiUnit
from cosim.units.protocol import ports_from

LAWS = ("dipole", "ucore")
CONTACTS = ("sphere", "shape")


@dataclass(frozen=True)
class Element:
    name: str
    contact_radius: float  # [m]
    turns: float = 0.0  # coils only (ucore law) [1]
    shape: Cylinder | None = None  # the solid cylinder of the shape contact

    @property
    def is_coil(self) -> bool:
        return self.turns > 0


@dataclass(frozen=True)
class Law:
    """A force law and its settings (``gap_area`` [m²] and ``min_gap`` [m]: ``ucore`` only)."""

    name: str = "dipole"
    gap_area: float = 1e-4
    min_gap: float = 5e-4


def pair_names(elements: list[Element]) -> list[tuple[Element, Element]]:
    return list(combinations(elements, 2))


def _check(elements: list[Element], law: Law, contact: str) -> None:
    if law.name not in LAWS:
        raise CosimError(f"unknown magnetic law '{law.name}' (expected {', '.join(LAWS)})")
    if contact not in CONTACTS:
        raise CosimError(f"unknown contact model '{contact}' (expected {', '.join(CONTACTS)})")
    if contact == "shape" and any(e.shape is None for e in elements):
        raise CosimError("the shape contact needs every element's cylinder (Element.shape)")


def _pair_contact(
    a: Element,
    b: Element,
    r: ca.SX,
    dv: ca.SX,
    axes: tuple[ca.SX, ca.SX],
    contact: str,
    stiffness: float,
    damping: float,
) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """Contact force on ``b``, torques on ``a`` and ``b``, and the pair's gap output."""
    if contact == "shape" and a.shape is not None and b.shape is not None:
        return shape_contact(r, dv, axes[0], axes[1], a.shape, b.shape, stiffness, damping)
    dist = a.contact_radius + b.contact_radius
    zero = ca.SX.zeros(3)
    return contact_force(r, dv, dist, stiffness, damping), zero, zero, ca.norm_2(r) - dist


def build_function(
    elements: list[Element],
    contact_stiffness: float,
    contact_damping: float,
    law: Law | None = None,
    contact: str = "sphere",
) -> tuple[ca.Function, list[tuple[str, int, str]], list[tuple[str, int, str]]]:
    """The CasADi function of the block and its input/output port specs."""
    law = law or Law()
    _check(elements, law, contact)
    in_spec: list[tuple[str, int, str]] = []
    syms: dict[str, tuple[ca.SX, ca.SX, ca.SX, ca.SX]] = {}
    current: dict[str, ca.SX] = {}
    for e in elements:
        syms[e.name] = (
            ca.SX.sym(f"{e.name}_p", 3),
            ca.SX.sym(f"{e.name}_a", 3),
            ca.SX.sym(f"{e.name}_v", 3),
            ca.SX.sym(f"{e.name}_m"),
        )
        in_spec += [
            (f"{e.name}_position", 3, "m"),
            (f"{e.name}_axis", 3, "1"),
            (f"{e.name}_velocity", 3, "m/s"),
            (f"{e.name}_moment", 1, "A.m2"),
        ]
        if e.is_coil:  # used by the ucore law; present for every law so scenes can switch laws
            current[e.name] = ca.SX.sym(f"{e.name}_i")
            in_spec.append((f"{e.name}_current", 1, "A"))
    moment = {e.name: syms[e.name][3] * syms[e.name][1] for e in elements}
    fmag = {e.name: ca.SX.zeros(3) for e in elements}
    fcon = {e.name: ca.SX.zeros(3) for e in elements}
    field = {e.name: ca.SX.zeros(3) for e in elements}
    tcon = {e.name: ca.SX.zeros(3) for e in elements}
    pair_out: list[ca.SX] = []
    for a, b in pair_names(elements):
        pa, pb = syms[a.name][0], syms[b.name][0]
        r = pb - pa
        rn = ca.norm_2(r)
        dist = a.contact_radius + b.contact_radius
        if law.name == "dipole":
            f_ab = dipole_force(moment[a.name], moment[b.name], r)  # on b from a
            field[b.name] += dipole_field(moment[a.name], r)
            field[a.name] += dipole_field(moment[b.name], -r)
        else:
            if a.is_coil == b.is_coil:
                raise CosimError(f"ucore law: pair {a.name}-{b.name} must be one coil and one plate element")
            coil = a if a.is_coil else b
            l_gap = ca.fmax(rn - dist, 0.0) + law.min_gap  # penetration of the contact does not close the gap
            pull = ucore_force(current[coil.name], coil.turns, law.gap_area, l_gap)
            toward_a = -r / rn  # direction from b to a
            f_ab = pull * toward_a if coil is a else -pull * toward_a
        fmag[b.name] += f_ab
        fmag[a.name] -= f_ab
        dv = syms[b.name][2] - syms[a.name][2]
        fc, ta, tb, sd = _pair_contact(
            a, b, r, dv, (syms[a.name][1], syms[b.name][1]), contact, contact_stiffness, contact_damping
        )
        tcon[a.name] += ta
        tcon[b.name] += tb
        fcon[b.name] += fc
        fcon[a.name] -= fc
        pair_out += [rn, sd]
    outs: list[ca.SX] = []
    out_spec: list[tuple[str, int, str]] = []
    for e in elements:
        torque = v.cross(moment[e.name], field[e.name])
        if contact == "shape":
            torque = torque + tcon[e.name]
        outs += [fmag[e.name] + fcon[e.name], fmag[e.name], fcon[e.name], torque]
        out_spec += [
            (f"{e.name}_force", 3, "N"),
            (f"{e.name}_magnetic_force", 3, "N"),
            (f"{e.name}_contact_force", 3, "N"),
            (f"{e.name}_torque", 3, "N.m"),
        ]
    for a, b in pair_names(elements):
        out_spec += [(f"distance_{a.name}_{b.name}", 1, "m"), (f"gap_{a.name}_{b.name}", 1, "m")]
    outs += pair_out
    inputs = []
    for e in elements:
        inputs.append(ca.vertcat(*syms[e.name]))
        if e.name in current:
            inputs.append(current[e.name])
    u = ca.vertcat(*inputs)
    f = ca.Function("magnetics", [u], [ca.vertcat(*outs)])
    return f, in_spec, out_spec


def magnetics_unit(
    name: str,
    elements: list[Element],
    contact_stiffness: float,
    contact_damping: float,
    law: Law | None = None,
    contact: str = "sphere",
) -> CasadiUnit:
    f, in_spec, out_spec = build_function(elements, contact_stiffness, contact_damping, law, contact)
    return CasadiUnit(name, f, ports_from(in_spec), ports_from(out_spec))
