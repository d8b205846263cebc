"""Coil circuit with current dynamics and winding temperature (DESIGN §3.3).

States: current ``i`` [A] and winding temperature ``T`` [K]; input: drive
voltage ``V`` [V].

* ``L di/dt = V - R(T) i`` with ``R(T) = R20 (1 + α (T - 293.15 K))``;
* ``C_th dT/dt = R(T) i² - (T - T_amb) / R_th``;
* moment along the coil axis from :func:`cosim_models.magnetics.electromagnet_moment`
  (solenoid plus a soft core whose magnetisation follows the sign of ``i``).

``thermal=False`` builds the isothermal variant: no temperature state, the
winding held at ``T_amb``.  Scenes use it only when the loader has shown that
the resistance cannot drift by more than the scene's tolerance (DESIGN §4).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from . import T_REF
from .block import Block, Var
from .magnetics import electromagnet_moment

PARAMS = (
    Var("R20", "Ohm", "winding resistance at 20 degC"),
    Var("alpha", "1/K", "temperature coefficient of resistance"),
    Var("L", "H", "inductance"),
    Var("C_th", "J/K", "thermal capacity of the winding"),
    Var("R_th", "K/W", "thermal resistance winding to ambient"),
    Var("T_amb", "K", "ambient temperature"),
    Var("T_limit", "K", "insulation class temperature limit"),
    Var("turns", "1", "number of turns N"),
    Var("area", "m2", "solenoid cross-section S"),
    Var("core_remanence", "T", "core remanence B_r"),
    Var("core_volume", "m3", "core volume"),
    Var("core_current_scale", "A", "current scale i_ref of the core magnetisation law"),
)

OUTPUTS = (
    Var("current", "A", "coil current"),
    Var("temperature", "K", "winding temperature"),
    Var("resistance", "Ohm", "winding resistance R(T)"),
    Var("power", "W", "Joule power R(T) i^2"),
    Var("moment", "A.m2", "signed magnetic moment along the coil axis"),
    Var("temperature_margin", "K", "T_limit - T; negative means the limit is violated"),
)


def resistance(T: Any, R20: Any, alpha: Any) -> Any:
    """R(T) = R20 (1 + α (T - 293.15 K)) [Ω]."""
    return R20 * (1.0 + alpha * (T - T_REF))


def coil_derivatives(i: Any, T: Any, V: Any, p: dict[str, Any]) -> tuple[Any, Any]:
    """(di/dt [A/s], dT/dt [K/s]) of the coil circuit."""
    R = resistance(T, p["R20"], p["alpha"])
    di = (V - R * i) / p["L"]
    dT = (R * i**2 - (T - p["T_amb"]) / p["R_th"]) / p["C_th"]
    return di, dT


def coil_outputs(i: Any, T: Any, p: dict[str, Any]) -> list[Any]:
    """Outputs in the order of :data:`OUTPUTS`."""
    R = resistance(T, p["R20"], p["alpha"])
    m = electromagnet_moment(
        i, p["turns"], p["area"], p["core_remanence"], p["core_volume"], p["core_current_scale"]
    )
    return [i, T, R, R * i**2, m, p["T_limit"] - T]


def block(values: dict[str, float], thermal: bool = True) -> Block:
    """The coil :class:`Block` with parameter ``values`` (SI, keys of :data:`PARAMS`)."""
    ps = ca.SX.sym("p", len(PARAMS))
    p = {var.name: ps[k] for k, var in enumerate(PARAMS)}
    u = ca.SX.sym("u", 1)
    if thermal:
        x = ca.SX.sym("x", 2)
        i, T = x[0], x[1]
        di, dT = coil_derivatives(i, T, u[0], p)
        xdot = ca.vertcat(di, dT)
        states = (Var("i", "A", "coil current (state)"), Var("T", "K", "winding temperature (state)"))
        x0 = (0.0, float(values["T_amb"]))
    else:
        x = ca.SX.sym("x", 1)
        i, T = x[0], p["T_amb"]
        di, _ = coil_derivatives(i, T, u[0], p)
        xdot = di
        states = (Var("i", "A", "coil current (state)"),)
        x0 = (0.0,)
    y = ca.vertcat(*coil_outputs(i, T, p))
    name = "coil" if thermal else "coil_isothermal"
    f = ca.Function(name, [x, u, ps], [xdot, y], ["x", "u", "p"], ["xdot", "y"])
    return Block(
        name=name,
        states=states,
        inputs=(Var("voltage", "V", "drive voltage"),),
        params=PARAMS,
        outputs=OUTPUTS,
        function=f,
        x0=x0,
        p0=tuple(float(values[var.name]) for var in PARAMS),
        options={"thermal": thermal},
    )
