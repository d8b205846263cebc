"""Coil circuit with current dynamics and winding temperature (docs/physics.md, "Coil circuit").

States: current ``i`` [A] and winding temperature ``T`` [K]; input: drive
voltage ``V`` [V].

* ``L di/dt = V - R(T) i`` with ``R(T) = R20 (1 + α (T - 293.15 K))``;
* ``C_th dT/dt = R(T) i² - (T - T_amb) / R_th``;
* moment along the coil axis from :func:`cosim_models.magnetics.electromagnet_moment`
  (solenoid plus a soft core whose magnetisation follows the sign of ``i``), with the
  core law ``core_law``: ``"paper"`` (the paper's remanence ``M_r V_core tanh(i/i_ref)``) or
  ``"soft_iron"`` (magnetisation induced by the winding's field, limited by the core's
  demagnetising factor and its saturation, plus an optional residual after switch-off held by
  a memory state ``s``; docs/physics.md, "Magnet and electromagnet moments").

``thermal=False`` builds the isothermal variant: no temperature state, the
winding held at ``T_amb``.  Scenes use it only when the loader has shown that
the resistance cannot drift by more than the scene's tolerance (docs/physics.md, "Thermal-state omission").

:func:`driven_block` is the same coil behind a current-controlled driver
(docs/physics.md, "Current-controlled driver": finite bandwidth, voltage ceiling): input the current set-point
``i_ref`` [A]; the driver applies ``V = clip(R(T) i + L ω_c (i_ref - i), ±V_max)``
(feedback linearisation: unsaturated, ``L di/dt = L ω_c (i_ref - i)``, a
first-order lag of bandwidth ω_c), then ``L di/dt = V - R(T) i`` as above.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from . import T_REF
from .block import Block, Var
from .magnetics import CORE_LAWS, electromagnet_moment, soft_iron_constants
from .vec import fmax, tanh

PARAMS = (
    Var("R20", "Ohm", "winding resistance at 20 degC", check="positive"),
    Var("alpha", "1/K", "temperature coefficient of resistance", check="nonnegative"),
    Var("L", "H", "inductance", check="positive"),
    Var("C_th", "J/K", "thermal capacity of the winding", check="positive"),
    Var("R_th", "K/W", "thermal resistance winding to ambient", check="positive"),
    Var("T_amb", "K", "ambient temperature", check="positive"),
    Var("T_limit", "K", "insulation class temperature limit", check="positive"),
    Var("turns", "1", "number of turns N", check="positive"),
    Var("area", "m2", "solenoid cross-section S", check="positive"),
    Var("core_remanence", "T", "core remanence B_r", check="nonnegative"),
    Var("core_volume", "m3", "core volume", check="nonnegative"),
    Var("core_current_scale", "A", "current scale i_ref of the core magnetisation law", check="positive"),
)

OUTPUTS = (
    Var("current", "A", "coil current"),
    Var("temperature", "K", "winding temperature"),
    Var("resistance", "Ohm", "winding resistance R(T)"),
    Var("power", "W", "Joule power R(T) i^2"),
    Var("moment", "A.m2", "signed magnetic moment along the coil axis"),
    Var("temperature_margin", "K", "T_limit - T; negative means the limit is violated"),
)


GEOMETRY = (
    Var("mass", "kg", "mass of coil and core (loads the finger it is mounted on)", check="nonnegative"),
    Var("length", "m", "coil length along its axis", check="positive"),
    Var("diameter", "m", "coil outer diameter", check="positive"),
    Var("contact_radius", "m", "contact radius of the element (sphere contact model)", check="nonnegative"),
)
"""Coil properties outside the circuit equations (parameter-file values used by the mechanics,
the contact law and the finite-size magnetics)."""

DRIVER_PARAMS = (
    Var("driver_bandwidth", "rad/s", "closed-loop bandwidth omega_c of the current driver", check="positive"),
    Var("voltage_max", "V", "voltage ceiling V_max of the current driver", check="positive"),
)
"""Extra parameters of :func:`driven_block` (scene values, not the coil's parameter file)."""

DRIVEN_OUTPUTS = (*OUTPUTS, Var("voltage", "V", "voltage applied by the current driver"))

SOFT_IRON_FMU = (
    Var("core_saturation_moment", "A.m2", "saturation moment M_s V_core of the core", check="nonnegative"),
    Var(
        "core_soft_current_scale",
        "A",
        "current i_s of the soft-iron law m_core = M_s V tanh(i/i_s)",
        check="positive",
    ),
    Var("core_residual_moment", "A.m2", "residual moment of the core after switch-off", check="nonnegative"),
    Var("core_switch_current", "A", "current whose mean field is the coercive field", check="positive"),
)
"""FMU parameters of the ``soft_iron`` core law, derived from the parameter file by
:func:`cosim_models.magnetics.soft_iron_constants`."""


def resistance(T: Any, R20: Any, alpha: Any) -> Any:
    """R(T) = R20 (1 + α (T - 293.15 K)) [Ω]."""
    return R20 * (1.0 + alpha * (T - T_REF))


def coil_derivatives(i: Any, T: Any, V: Any, p: dict[str, Any]) -> tuple[Any, Any]:
    """(di/dt [A/s], dT/dt [K/s]) of the coil circuit."""
    R = resistance(T, p["R20"], p["alpha"])
    di = (V - R * i) / p["L"]
    dT = (R * i**2 - (T - p["T_amb"]) / p["R_th"]) / p["C_th"]
    return di, dT


def driver_voltage(i: Any, T: Any, i_ref: Any, p: dict[str, Any]) -> Any:
    """Applied voltage [V] of the current driver: ``clip(R(T) i + L ω_c (i_ref - i), ±V_max)``.

    ``p`` holds the coil parameters and ``driver_bandwidth`` [rad/s], ``voltage_max`` [V].
    """
    R = resistance(T, p["R20"], p["alpha"])
    command = R * i + p["L"] * p["driver_bandwidth"] * (i_ref - i)
    v_max = p["voltage_max"]
    return -fmax(-fmax(command, -v_max), -v_max)  # min(max(command, -V_max), V_max)


def coil_outputs(i: Any, T: Any, p: dict[str, Any], memory: Any = None) -> list[Any]:
    """Outputs in the order of :data:`OUTPUTS`; ``memory`` is the soft-iron core's state ``s``
    (``None``: the paper's law)."""
    R = resistance(T, p["R20"], p["alpha"])
    if memory is None:
        m = electromagnet_moment(
            i, p["turns"], p["area"], p["core_remanence"], p["core_volume"], p["core_current_scale"]
        )
    else:
        m = soft_iron_moment(i, memory, p)
    return [i, T, R, R * i**2, m, p["T_limit"] - T]


def soft_iron_moment(i: Any, s: Any, p: dict[str, Any]) -> Any:
    """Moment [A·m²] of the ``soft_iron`` law: ``N S i + M_s V tanh(i/i_s) + m_res s``."""
    induced = p["core_saturation_moment"] * tanh(i / p["core_soft_current_scale"])
    return p["turns"] * i * p["area"] + induced + p["core_residual_moment"] * s


def memory_derivative(i: Any, s: Any, p: dict[str, Any]) -> Any:
    """ds/dt [1/s] of the core's memory ``s`` in [-1, 1] (the sign of its residual).

    ``ds/dt = (R20/L) tanh(x²) (tanh(8x) − s)``, ``x = i / i_c`` with ``i_c`` the current whose
    mean field is the coercive field (a smoothed hysteron): above ``i_c`` the memory moves to
    the sign of the current within a few ``L/R20``; below ``i_c/2`` it barely moves, so at zero
    current it holds.  Smoothing cost: a switch-off through ``i_c`` at the electrical time
    constant keeps 99.4 % of the residual (docs/physics.md).
    """
    x = i / p["core_switch_current"]
    return (p["R20"] / p["L"]) * tanh(x * x) * (tanh(8.0 * x) - s)


def block(values: dict[str, float], thermal: bool = True, core_law: str = "paper") -> Block:
    """The coil :class:`Block` with parameter ``values`` (SI, keys of :data:`PARAMS`; for
    ``core_law = "soft_iron"`` also the geometry and :data:`~cosim_models.magnetics.SOFT_IRON`)."""
    return _block(values, thermal, driven=False, core_law=core_law)


def driven_block(values: dict[str, float], thermal: bool = True, core_law: str = "paper") -> Block:
    """The current-driven coil :class:`Block`: input ``current_setpoint`` [A].

    ``values`` holds the keys of :data:`PARAMS` and :data:`DRIVER_PARAMS` (SI);
    the outputs are :data:`OUTPUTS` plus the applied ``voltage`` [V].
    """
    return _block(values, thermal, driven=True, core_law=core_law)


def _block(values: dict[str, float], thermal: bool, driven: bool, core_law: str = "paper") -> Block:
    if core_law not in CORE_LAWS:
        raise ValueError(f"unknown core law {core_law!r} (known: {', '.join(CORE_LAWS)})")
    soft = core_law == "soft_iron"
    params: tuple[Var, ...] = PARAMS + DRIVER_PARAMS if driven else PARAMS
    if soft:
        params = params + SOFT_IRON_FMU
        values = {**values, **soft_iron_constants(values)}
    ps = ca.SX.sym("p", len(params))
    p = {var.name: ps[k] for k, var in enumerate(params)}
    u = ca.SX.sym("u", 1)
    if thermal:
        x = ca.SX.sym("x", 2)
        i, T = x[0], x[1]
        states: tuple[Var, ...] = (
            Var("i", "A", "coil current (state)"),
            Var("T", "K", "winding temperature (state)"),
        )
        x0: tuple[float, ...] = (0.0, float(values["T_amb"]))
    else:
        x = ca.SX.sym("x", 1)
        i, T = x[0], p["T_amb"]
        states = (Var("i", "A", "coil current (state)"),)
        x0 = (0.0,)
    V = driver_voltage(i, T, u[0], p) if driven else u[0]
    di, dT = coil_derivatives(i, T, V, p)
    xdot = ca.vertcat(di, dT) if thermal else di
    memory = None
    if soft:  # the core's memory state s, last
        s = ca.SX.sym("s", 1)
        memory = s[0]
        x = ca.vertcat(x, s)
        xdot = ca.vertcat(xdot, memory_derivative(i, memory, p))
        states = (*states, Var("s", "1", "soft-iron core memory: sign of the residual (state)"))
        x0 = (*x0, 0.0)
    outputs = coil_outputs(i, T, p, memory) + ([V] if driven else [])
    y = ca.vertcat(*outputs)
    name = ("coil_current_driven" if driven else "coil") + ("" if thermal else "_isothermal")
    name += "_soft_iron" if soft else ""
    f = ca.Function(name, [x, u, ps], [xdot, y], ["x", "u", "p"], ["xdot", "y"])
    if driven:
        inputs = (Var("current_setpoint", "A", "current set-point i_ref of the driver"),)
    else:
        inputs = (Var("voltage", "V", "drive voltage"),)
    return Block(
        name=name,
        states=states,
        inputs=inputs,
        params=params,
        outputs=DRIVEN_OUTPUTS if driven else OUTPUTS,
        function=f,
        x0=x0,
        p0=tuple(float(values[var.name]) for var in params),
        options=({"thermal": thermal, "drive": "current"} if driven else {"thermal": thermal})
        | ({"core_law": core_law} if soft else {}),
    )
