"""Scene outcomes computed beside the co-simulation: thresholds by root solves.

``noncontact`` (paper §III-B): for each force law the largest gap at which the
pull on the plate still exceeds its weight, found by a bracketed root solve
(Brent) on ``F(gap) - m g``, not by a sweep.  The gap is the distance from the
coil's pole face to the top of the plate's magnet (the scene's ``gap``):

* U-core law: ``F = μ0 N² i² A_g / (4 l_g²)`` with ``l_g = gap + min_gap``, so
  the threshold is ``sqrt(μ0 N² i² A_g / (4 m g)) - min_gap`` in closed form;
* dipole law: coil and plate magnet coaxial, centre distance ``gap + d_c``.

The current is the coil's steady current at ambient temperature,
``i = V / R(T_amb)``, the most favourable case for lifting.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr
from cosim_models.magnetics import (
    cylinder_volume,
    dipole_force,
    electromagnet_moment,
    permanent_magnet_moment,
    ucore_force,
)
from scipy.optimize import brentq

from .scenario import Assembly, steady_current

GAP_GRID = np.geomspace(1e-4, 0.1, 120)
"""Gaps [m] at which the pull curves are tabulated (plots, notebooks)."""


def _pull_laws(assembly: Assembly) -> tuple[dict[str, Any], float, dict[str, float]]:
    sc = assembly.scene
    plate = sc.report["plate"] if sc.report else ""
    pp = sc.parts[plate]
    coil, magnet = pp["below"], pp["magnet"]
    mag = next(n for n, p in sc.parts.items() if p["type"] == "magnetics" and coil in p["elements"])
    cv = assembly.parameter_sets[coil].values
    mv = assembly.parameter_sets[magnet].values
    weight = assembly.parameter_sets[plate].values["mass"] * abs(float(sc.scene["gravity"][2]))
    i = abs(steady_current(sc.parts[coil], cv))
    m_coil = electromagnet_moment(
        i, cv["turns"], cv["area"], cv["core_remanence"], cv["core_volume"], cv["core_current_scale"]
    )
    m_mag = permanent_magnet_moment(mv["remanence"], cylinder_volume(mv["diameter"], mv["height"]))
    d_c = cv["contact_radius"] + mv["contact_radius"]
    area, min_gap = sc.parts[mag]["gap_area"], sc.parts[mag]["min_gap"]

    def ucore(gap: Any) -> Any:
        return ucore_force(i, cv["turns"], area, np.asarray(gap) + min_gap)

    def dipole(gap: Any) -> Any:
        d = np.asarray(gap, dtype=float) + d_c
        z = np.zeros_like(d)
        m1 = np.stack([z, z, z + m_coil])
        m2 = np.stack([z, z, z + m_mag])
        r = np.stack([z, z, -d])  # magnet below the coil
        return dipole_force(m1, m2, r)[2]  # +z: towards the coil

    info = {"current": i, "coil_moment": m_coil, "magnet_moment": m_mag, "min_gap": min_gap, "gap_area": area}
    return {"ucore": ucore, "dipole": dipole}, weight, info


def lift_thresholds(assembly: Assembly) -> tuple[dict[str, float], float, dict[str, float]]:
    """Largest lifting gap [m] per law, the plate weight [N] and the inputs used."""
    laws, weight, info = _pull_laws(assembly)
    out = {}
    for name, pull in laws.items():
        f = lambda g, pull=pull: float(pull(g)) - weight  # noqa: E731
        lo, hi = 1e-9, 1.0
        out[name] = brentq(f, lo, hi, xtol=1e-15, rtol=1e-14) if f(lo) > 0 > f(hi) else float("nan")
    return out, weight, info


def noncontact_outcome(assembly: Assembly, ds: xr.Dataset) -> xr.Dataset:
    """Add thresholds, pull curves and the paper-vs-simulation verdict to a noncontact run."""
    thresholds, weight, info = lift_thresholds(assembly)
    laws, _, _ = _pull_laws(assembly)
    names = list(thresholds)
    ds = ds.assign_coords(
        law=("law", np.array(names), {"long_name": "force law"}),
        gap_grid=("gap_grid", GAP_GRID, {"units": "m", "long_name": "pole face to magnet top"}),
    )
    ds["lift_threshold_gap"] = (
        ("law",),
        np.array([thresholds[n] for n in names]),
        {"units": "m", "long_name": "largest gap at which the pull exceeds the weight (root solve)"},
    )
    ds["pull_force"] = (
        ("law", "gap_grid"),
        np.array([laws[n](GAP_GRID) for n in names]),
        {"units": "N", "long_name": "magnetic pull on the plate at the steady current"},
    )
    ds["plate_weight"] = ((), weight, {"units": "N", "long_name": "plate weight m g"})
    ds["operating_current"] = (
        (),
        info["current"],
        {"units": "A", "long_name": "steady current V / R(T_amb)"},
    )
    gap0 = (
        float(assembly.scene.parts[assembly.scene.report["plate"]]["gap"]) if assembly.scene.report else 0.0
    )
    law = next(p["law"] for p in assembly.scene.parts.values() if p["type"] == "magnetics")
    lines = [
        f"initial gap {gap0 * 1e3:.1f} mm; plate weight {weight:.3f} N; steady current {info['current']:.3f} A",
        "largest lifting gap: " + ", ".join(f"{n} {thresholds[n] * 1e3:.2f} mm" for n in names),
        f"simulated with the {law} law: {'lift' if bool(ds['lift']) else 'no lift'}",
    ]
    if gap0 > max(thresholds.values()):
        lines.append(
            f"the paper's claim (lift from {gap0 * 1e2:.0f} cm) does not hold with its parameters: "
            f"the pull at {gap0 * 1e3:.0f} mm is {float(laws['ucore'](gap0)) * 1e3:.2f} mN (U-core) and "
            f"{float(laws['dipole'](gap0)) * 1e3:.2f} mN (dipole) against a weight of {weight * 1e3:.0f} mN"
        )
    ds.attrs["outcome"] = "\n".join(lines)
    return ds


def describe(assembly: Assembly, ds: xr.Dataset) -> xr.Dataset:
    """Add the scene's outcome (``attrs["outcome"]``: what the paper claims, what we find)."""
    report = assembly.scene.report
    if report is None:
        return ds
    if report["plate"]:
        return noncontact_outcome(assembly, ds)
    lines = []
    if report["tips"]:
        d0, d1 = float(ds["initial_tip_distance"]), float(ds["final_tip_distance"])
        lines.append(f"tip distance {d0 * 1e2:.2f} cm -> {d1 * 1e2:.2f} cm")
        if not np.isfinite(float(ds.get("contact_time", np.nan))):  # a contact-free end state
            lines += _finger_pair_statics(assembly, ds)
    if "contact_time" in ds:
        ct = float(ds["contact_time"])
        lines.append(f"contact at {ct * 1e3:.1f} ms" if np.isfinite(ct) else "no contact")
    ds.attrs["outcome"] = "; ".join(lines)
    return ds


def _finger_pair_statics(assembly: Assembly, ds: xr.Dataset) -> list[str]:
    """Static equilibrium of a two-finger scene and whether it is stable (paper §V)."""
    from .calibrate import equilibrium_stability
    from .errors import CosimError

    finger = assembly.scene.report["tips"][0] if assembly.scene.report else ""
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
