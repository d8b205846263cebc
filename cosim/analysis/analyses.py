"""Analysis scenes: computations that need no co-simulation.

* ``funnel`` (paper §II-B, eq. 1, Fig. 1): a free dipole near a fixed one
  moves by ``p_{t+1} = argmin_{p ∈ I(p_t)} U(p)``: the potential energy
  ``U = -m_free·B_fixed`` is evaluated on a disc neighbourhood ``I(p_t)`` of
  the stated radius (``rings`` × ``directions`` points and ``p_t`` itself, in
  a plane through ``p_t``); points closer to the fixed magnet than the contact
  distance are projected radially onto the contact sphere (the magnets cannot
  interpenetrate).  The free dipole is ``aligned`` with the local field (a
  free magnet turns into the field: ``U = -|m||B|``) or keeps a ``fixed``
  axis.  The sequence stops when ``p_t`` itself is the minimum.  Because
  ``p_t`` is a candidate, the energy never increases.
* ``thin_object`` (paper Fig. 6, §V): two fingertip coils, coaxial and
  attracting (N-S-N-S), close on a thin object of relative permeability 1
  (the flux passes as through air), their pole faces on the object: centre
  distance ``t + 2 r_c``.  The holding (normal) force is the dipole attraction
  at that distance; the object is held while friction on its two faces
  carries its weight, ``2 μ F_n ≥ m g``.  The largest thickness that holds is
  a root solve.  Coil currents are the steady ``V / R(T_amb)``.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from cosim_models import coil as coil_model
from cosim_models.magnetics import (
    cylinder_volume,
    dipole_energy,
    dipole_field,
    dipole_force,
    electromagnet_moment,
    permanent_magnet_moment,
)
from scipy.optimize import brentq

from cosim.config import params
from cosim.config.scene import Scene
from cosim.errors import InputError

_PLANES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}


def _unit(source: str, key: str, raw: list[float]) -> np.ndarray:
    a = np.asarray(raw, dtype=float)
    n = float(np.linalg.norm(a))
    if n == 0.0:
        raise InputError(source, key, "expected a non-zero axis vector")
    return a / n


def _magnet(source: str, key: str, name: str) -> tuple[float, float, params.ParameterSet]:
    pset = params.load(name, "permanent_magnet", source, key)
    v = pset.values
    return (
        permanent_magnet_moment(v["remanence"], cylinder_volume(v["diameter"], v["height"])),
        v["contact_radius"],
        pset,
    )


def funnel_energy(p: np.ndarray, m_fixed: np.ndarray, m_free: float, axis: np.ndarray | None) -> np.ndarray:
    """Energy [J] of the free dipole at points ``p`` (3, ...) [m]; fixed dipole at the origin."""
    if axis is None:  # aligned with the local field: U = -|m| |B|
        b = dipole_field(m_fixed.reshape(3, *([1] * (p.ndim - 1))), p)
        return -m_free * np.sqrt(np.sum(b * b, axis=0))
    m2 = (m_free * axis).reshape(3, *([1] * (p.ndim - 1)))
    return dipole_energy(m_fixed.reshape(3, *([1] * (p.ndim - 1))), m2, p)


def run_funnel(sc: Scene) -> xr.Dataset:
    a = sc.analysis
    assert a is not None
    src = sc.source
    m_fixed_mag, r_fixed, pf = _magnet(src, "analysis.fixed", a["fixed"])
    m_free_mag, r_free, pm = _magnet(src, "analysis.free", a["free"])
    m_fixed = m_fixed_mag * _unit(src, "analysis.fixed_axis", a["fixed_axis"])
    axis = None if a["free_orientation"] == "aligned" else _unit(src, "analysis.free_axis", a["free_axis"])
    d_c = r_fixed + r_free
    start = np.asarray(a["start"], dtype=float)
    if np.linalg.norm(start) < d_c:
        raise InputError(
            src, "analysis.start", f"expected a start at least the contact distance {d_c * 1e3:g} mm away"
        )
    if a["directions"] < 3:
        raise InputError(
            src,
            "analysis.directions",
            f"expected at least 3 directions around a point, got {a['directions']}",
        )
    if a["rings"] * a["directions"] > 100_000:
        raise InputError(src, "analysis.rings", "expected rings x directions <= 100000 points per step")
    i, j = _PLANES[a["plane"]]
    rho = np.repeat(np.arange(1, a["rings"] + 1) / a["rings"], a["directions"]) * a["radius"]
    phi = np.tile(np.arange(a["directions"]) * 2 * np.pi / a["directions"], a["rings"])
    disc = np.zeros((3, rho.size + 1))
    disc[i, 1:] = rho * np.cos(phi)
    disc[j, 1:] = rho * np.sin(phi)
    p = start.copy()
    positions, energies, maps, points = [], [], [], []
    for _ in range(a["max_steps"]):
        cand = p[:, None] + disc
        dist = np.linalg.norm(cand, axis=0)
        inside = dist < d_c
        cand[:, inside] *= d_c / dist[inside]  # onto the contact sphere
        u = funnel_energy(cand, m_fixed, m_free_mag, axis)
        positions.append(p.copy())
        energies.append(float(u[0]))
        maps.append(u)
        points.append(cand.T.copy())
        k = int(np.argmin(u))
        if k == 0 or u[k] >= u[0]:
            break
        p = cand[:, k]
    else:
        positions.append(p.copy())
        energies.append(float(funnel_energy(p[:, None], m_fixed, m_free_mag, axis)[0]))
    n = len(positions)
    final = float(np.linalg.norm(positions[-1]))
    ds = xr.Dataset(
        {
            "funnel_position": (
                ("step", "xyz"),
                np.array(positions),
                {"units": "m", "long_name": "free dipole position p_t"},
            ),
            "funnel_energy": (
                ("step",),
                np.array(energies),
                {"units": "J", "long_name": "potential energy U(p_t)"},
            ),
            "energy_map": (
                ("map_step", "candidate"),
                np.array(maps),
                {"units": "J", "long_name": "potential energy on the neighbourhood of p_t"},
            ),
            "map_points": (
                ("map_step", "candidate", "xyz"),
                np.array(points),
                {"units": "m", "long_name": "neighbourhood points (inside-contact points projected)"},
            ),
            "contact_distance": ((), d_c, {"units": "m", "long_name": "contact distance of the two magnets"}),
            "final_distance": (
                (),
                final,
                {"units": "m", "long_name": "distance of the last p_t from the fixed magnet"},
            ),
        },
        coords={"step": np.arange(n), "map_step": np.arange(len(maps)), "xyz": ["x", "y", "z"]},
    )
    ds.attrs["parameter_sources"] = str({pf.name: pf.sources, pm.name: pm.sources})
    ds.attrs["outcome"] = (
        f"{n - 1} funnel steps; energy {'falls monotonically' if np.all(np.diff(energies) <= 0) else 'does NOT fall monotonically'}; "
        f"ends {final * 1e3:.3f} mm from the fixed magnet (contact distance {d_c * 1e3:.3f} mm)"
    )
    return ds


def holding_force(thickness: np.ndarray, moment: float, contact_radius: float) -> np.ndarray:
    """Attraction [N] between two coaxial equal dipoles with pole faces on an object of ``thickness`` [m]."""
    d = np.asarray(thickness, dtype=float) + 2.0 * contact_radius
    z = np.zeros_like(d)
    m = np.stack([z, z, z + moment])
    return -dipole_force(m, m, np.stack([z, z, d]))[2]  # force on the upper coil, towards the lower one


def run_thin_object(sc: Scene) -> xr.Dataset:
    a = sc.analysis
    assert a is not None
    src = sc.source
    pset = params.load(a["coil"], "coil", src, "analysis.coil")
    v = pset.values
    t_min, t_max = a["thickness"]
    if not 0 <= t_min < t_max:
        raise InputError(src, "analysis.thickness", "expected 0 <= min < max")
    if a["points"] < 2:
        raise InputError(
            src, "analysis.points", f"expected at least 2 points from min to max, got {a['points']}"
        )
    if a["voltage"] == 0:
        raise InputError(
            src, "analysis.voltage", "expected a non-zero voltage (no current: no holding force to analyse)"
        )
    current = abs(a["voltage"]) / coil_model.resistance(v["T_amb"], v["R20"], v["alpha"])
    moment = float(
        electromagnet_moment(
            current, v["turns"], v["area"], v["core_remanence"], v["core_volume"], v["core_current_scale"]
        )
    )
    t = np.linspace(t_min, t_max, a["points"])
    force = holding_force(t, moment, v["contact_radius"])
    g = abs(float(sc.scene["gravity"][2]))
    required = a["object_mass"] * g / (2.0 * a["friction"])

    def excess(x: float) -> float:
        return float(holding_force(np.array([x]), moment, v["contact_radius"])[0]) - required

    if excess(0.0) < 0:
        t_star = float("nan")
    else:
        hi = 1e-3
        while excess(hi) > 0 and hi < 10.0:
            hi *= 2
        t_star = brentq(excess, 0.0, hi, xtol=1e-15, rtol=1e-14) if excess(hi) < 0 else float("inf")
    ds = xr.Dataset(
        {
            "holding_force": (
                ("thickness",),
                force,
                {"units": "N", "long_name": "normal (holding) force on the object"},
            ),
            "required_normal_force": (
                (),
                required,
                {"units": "N", "long_name": "m g / (2 mu): normal force that holds the weight"},
            ),
            "max_thickness": (
                (),
                t_star,
                {"units": "m", "long_name": "largest thickness that still holds the object"},
            ),
            "coil_moment": (
                (),
                moment,
                {"units": "A.m2", "long_name": "moment of each coil at the steady current"},
            ),
            "coil_current": ((), current, {"units": "A", "long_name": "steady coil current V / R(T_amb)"}),
        },
        coords={"thickness": ("thickness", t, {"units": "m", "long_name": "object thickness"})},
    )
    ds.attrs["parameter_sources"] = str(pset.sources)
    if math.isnan(t_star):
        holds = f"does not hold {a['object_mass'] * 1e3:g} g with mu = {a['friction']:g} at any thickness"
    elif math.isinf(t_star):
        holds = f"holds {a['object_mass'] * 1e3:g} g with mu = {a['friction']:g} beyond 10 m"
    else:
        holds = f"holds {a['object_mass'] * 1e3:g} g with mu = {a['friction']:g} up to {t_star * 1e3:.2f} mm"
    ds.attrs["outcome"] = (
        f"holding force {force[0]:.3g} N at {t_min * 1e3:g} mm, {force[-1]:.3g} N at {t_max * 1e3:g} mm; "
        + holds
    )
    return ds


RUNNERS = {"funnel": run_funnel, "thin_object": run_thin_object}


def run(sc: Scene) -> xr.Dataset:
    """Run an analysis scene and return its dataset (with scene text and versions in attrs)."""
    assert sc.analysis is not None
    ds = RUNNERS[sc.analysis["type"]](sc)
    ds.attrs.update(
        {
            "scene_name": sc.name,
            "scene_source": sc.source,
            "scene_text": sc.text,
            "claim": sc.scene["claim"],
            "status": "ok",
            "message": "",
        }
    )
    return ds
