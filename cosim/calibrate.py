"""Calibration of the lateral finger stiffness on the abduction scene (DESIGN §3.4, paper §IV).

The paper reports that reversing one fingertip current spreads the tips to
4.3 cm.  The lateral joint stiffness of the finger is not published, so it is
*calibrated*: the value of ``k_lat`` for which the static equilibrium of the
abduction scene (both fingers, both coils at their steady currents, the
dipole forces and torques between the fingertip elements) has the target tip
distance.  The equilibrium is a Newton solve of the two chains' static
equations with the magnetic wrench of the scene's own magnetic block; the
outer problem is a bracketed root solve on ``k_lat``.  Adduction, run with
the calibrated value, is then a prediction.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from cosim_models import finger as finger_model
from cosim_models.magnetics import electromagnet_moment
from scipy.optimize import brentq

from . import scenario
from . import scene as scene_mod
from .adapters import CasadiUnit
from .errors import CosimError


def _equilibrium(assembly: scenario.Assembly, k_lat: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Static tip distance [m], joint angles [rad] and symmetrised stiffness matrix [N·m/rad]
    of a two-finger scene with lateral stiffness ``k_lat`` [N·m/rad]."""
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
    qs, residuals, tips = [], [], []
    syms: dict[str, Any] = {}
    for f in fingers:
        block = assembly.blocks[f]
        n = int(round(assembly.parameter_sets[f].values["segments"]))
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
        i_ss = scenario.steady_current(sc.parts[elem], cv)
        if what == "position":
            inputs.append(y[0:3])
        elif what == "axis":
            inputs.append(y[3:6])
        elif what == "velocity":
            inputs.append(ca.MX.zeros(3))
        elif what == "moment":
            inputs.append(
                electromagnet_moment(
                    i_ss,
                    cv["turns"],
                    cv["area"],
                    cv["core_remanence"],
                    cv["core_volume"],
                    cv["core_current_scale"],
                )
            )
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


def equilibrium_stability(assembly: scenario.Assembly, k_lat: float) -> dict[str, float]:
    """Tip distance [m] and the smallest eigenvalue [N·m/rad] of the static stiffness
    (the negative Jacobian of the static residual, symmetrised) at the equilibrium.
    A negative eigenvalue means the equilibrium is unstable."""
    d, _, stiffness = _equilibrium(assembly, k_lat)
    eig = np.linalg.eigvalsh(stiffness)
    return {
        "tip_distance": d,
        "min_stiffness_eigenvalue": float(eig[0]),
        "max_stiffness_eigenvalue": float(eig[-1]),
    }


def calibrate_lateral_stiffness(
    scene: str = "abduction", target: float = 0.043, bracket: tuple[float, float] = (0.05, 5.0)
) -> dict[str, float]:
    """``k_lat`` [N·m/rad] for which the scene's static tip distance is ``target`` [m]."""
    assembly = scenario.assemble(scene_mod.load(scene))

    def miss(k: float) -> float:
        return _equilibrium(assembly, k)[0] - target

    lo, hi = bracket
    f_lo, f_hi = miss(lo), miss(hi)
    if f_lo * f_hi > 0:
        raise CosimError(
            f"no lateral stiffness in [{lo:g}, {hi:g}] N.m/rad gives a tip distance of {target * 1e2:g} cm "
            f"(got {(f_lo + target) * 1e2:.2f} cm and {(f_hi + target) * 1e2:.2f} cm)"
        )
    k = brentq(miss, lo, hi, xtol=1e-10, rtol=1e-10)
    return {"k_lat": k, "tip_distance": miss(k) + target, "target": target}
