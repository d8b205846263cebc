"""The magnetic interaction as a native co-simulation unit (DESIGN §3.1, §3.5).

For the elements ``e`` of a scene (coils and permanent magnets) the unit takes
``e_position`` [m], ``e_axis`` [1], ``e_velocity`` [m/s] and ``e_moment``
[A·m²] and returns, for every element, the pairwise-summed dipole force
``e_magnetic_force`` [N] and torque ``e_torque`` [N·m], the contact force
``e_contact_force`` [N] and their sum ``e_force`` [N]; for every pair
``a, b`` the centre distance ``distance_a_b`` [m] and the ``gap_a_b`` [m]
(distance minus contact distance, 0 at contact).  Each pair force is
computed once and applied with opposite signs, so Newton's third law holds
to the last bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import casadi as ca
from cosim_models import vec as v
from cosim_models.contact import contact_force
from cosim_models.magnetics import dipole_field, dipole_force

from .adapters import CasadiUnit, ports_from


@dataclass(frozen=True)
class Element:
    name: str
    contact_radius: float  # [m]


def pair_names(elements: list[Element]) -> list[tuple[Element, Element]]:
    return list(combinations(elements, 2))


def build_function(
    elements: list[Element], contact_stiffness: float, contact_damping: float
) -> tuple[ca.Function, list[tuple[str, int, str]], list[tuple[str, int, str]]]:
    """The CasADi function of the block and its input/output port specs."""
    in_spec: list[tuple[str, int, str]] = []
    syms: dict[str, tuple[ca.SX, ca.SX, ca.SX, ca.SX]] = {}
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
    moment = {e.name: syms[e.name][3] * syms[e.name][1] for e in elements}
    fmag = {e.name: ca.SX.zeros(3) for e in elements}
    fcon = {e.name: ca.SX.zeros(3) for e in elements}
    field = {e.name: ca.SX.zeros(3) for e in elements}
    pair_out: list[ca.SX] = []
    for a, b in pair_names(elements):
        pa, pb = syms[a.name][0], syms[b.name][0]
        r = pb - pa
        f_ab = dipole_force(moment[a.name], moment[b.name], r)  # on b from a
        fmag[b.name] += f_ab
        fmag[a.name] -= f_ab
        field[b.name] += dipole_field(moment[a.name], r)
        field[a.name] += dipole_field(moment[b.name], -r)
        dist = a.contact_radius + b.contact_radius
        fc = contact_force(r, syms[b.name][2] - syms[a.name][2], dist, contact_stiffness, contact_damping)
        fcon[b.name] += fc
        fcon[a.name] -= fc
        rn = ca.norm_2(r)
        pair_out += [rn, rn - dist]
    outs: list[ca.SX] = []
    out_spec: list[tuple[str, int, str]] = []
    for e in elements:
        torque = v.cross(moment[e.name], field[e.name])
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
    u = ca.vertcat(*[ca.vertcat(*syms[e.name]) for e in elements])
    f = ca.Function("magnetics", [u], [ca.vertcat(*outs)])
    return f, in_spec, out_spec


def magnetics_unit(
    name: str, elements: list[Element], contact_stiffness: float, contact_damping: float
) -> CasadiUnit:
    f, in_spec, out_spec = build_function(elements, contact_stiffness, contact_damping)
    return CasadiUnit(name, f, ports_from(in_spec), ports_from(out_spec))
