"""The shape contact and the soft-iron core law in scenes (docs/physics.md, "Objects, table and
contact" and "Magnet and electromagnet moments")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from cosim_models import finite as fin

import cosim
from cosim.config import params

pytestmark = pytest.mark.slow


def test_guidance_shape_contact_is_where_the_real_cylinders_touch() -> None:
    """Contact time with ``contact = "shape"``: at the first sample with sd <= 0 the exact
    clearance of the two cylinders (``touching_distance``, an independent convex solver) is 0."""
    ds = cosim.run("guidance", overrides={"parts.magnetics.contact": "shape"}, stop_time=0.12)
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    ct = float(ds["contact_time"])
    assert math.isfinite(ct)
    t = ds["time"].values
    k = int(np.searchsorted(t, ct))  # first sample at or after contact
    pc, ac = ds["finger__tip_position"].values, ds["finger__tip_axis"].values
    pt, at = ds["target__position"].values, ds["target__axis"].values
    coil = fin.coil_geometry(params.load("paper_coil", "coil").values)
    magnet = fin.magnet_geometry(params.load("n52_d10h5", "permanent_magnet").values)
    for j, tol in ((k - 1, 1e-3), (k, 0.2e-3)):
        r = pt[j] - pc[j]
        q = fin.canonical_pose(r[:, None], ac[j][:, None], at[j][:, None])
        pose = np.array([q["d"], q["theta"], q["u_rho"], q["u_phi"]]).reshape(4, 1)
        clearance = float(np.linalg.norm(r) - fin.touching_distance(coil, magnet, pose)[0])
        gap = float(ds["gap"].values[j])
        assert abs(clearance - gap) < tol  # the two computations agree near contact
    assert float(ds["gap"].values[k - 1]) > 0.0 >= float(ds["gap"].values[k])
    # the sphere model's contact comes later: its spheres touch after the real bodies
    sphere = cosim.run("guidance", stop_time=0.12)
    assert float(sphere["contact_time"]) > ct


def test_finite_law_takes_the_same_shape_contact() -> None:
    """The finite unit (direct mode) with ``contact = "shape"``: the same contact force, gap and
    contact torque as the dipole unit's shape contact, on top of the finite magnetic law."""
    from cosim_models.shapes import Cylinder

    from cosim.units import finite as fu
    from cosim.units.magnetics import Element, build_function

    cv = params.load("paper_coil", "coil").values
    mv = params.load("n52_d10h5", "permanent_magnet").values
    geometry = {"coil": fin.coil_geometry(cv), "target": fin.magnet_geometry(mv)}
    elements = [
        Element("coil", cv["contact_radius"], cv["turns"], Cylinder(cv["diameter"] / 2, cv["length"] / 2)),
        Element("target", mv["contact_radius"], 0.0, Cylinder(mv["diameter"] / 2, mv["height"] / 2)),
    ]
    tilt = np.array([np.sin(0.4), 0.0, np.cos(0.4)])
    u = np.concatenate(  # coil at the origin along z, the magnet tilted and 0.3 mm into its face
        [
            np.zeros(3),
            [0, 0, 1.0],
            np.zeros(3),
            [1.1],
            [0.41],
            [0.001, 0, 0.01395],
            tilt,
            [0, 0, -0.05],
            [0.3125],
        ]
    )
    out = {}
    for contact in ("sphere", "shape"):
        unit = fu.finite_unit("m", elements, 2e4, 20.0, geometry, contact=contact)
        dip, _, spec = build_function(elements, 2e4, 20.0, contact=contact)
        y_fin, y_dip = unit.evaluate(u), np.asarray(dip(u)).ravel()
        names, k = {}, 0
        for name, size, _ in spec:
            names[name] = slice(k, k + size)
            k += size
        out[contact] = (y_fin, y_dip, names)
    (fs, ds, names), (fh, dh, _) = out["sphere"], out["shape"]
    for key in ("coil_contact_force", "target_contact_force", "gap_coil_target"):
        np.testing.assert_allclose(fh[names[key]], dh[names[key]], rtol=1e-12, atol=1e-15)
    assert fh[names["gap_coil_target"]][0] < 0.0  # in contact
    for e in ("coil", "target"):  # the contact torque comes on top of each law's magnetic torque
        key = names[f"{e}_torque"]
        np.testing.assert_allclose(fh[key] - fs[key], dh[key] - ds[key], rtol=1e-9, atol=1e-15)


def test_soft_iron_coil_fmu_gives_the_law_and_keeps_the_residual() -> None:
    """The soft-iron coil FMU's moment is the law at its current; with the paper's 0.49 T as the
    residual the memory state adds (J_res/μ0) V_core once the current is on."""
    from cosim_models import MU0
    from cosim_models.magnetics import coil_moment

    values = params.load("paper_coil", "coil").values
    ds = cosim.run("guidance", overrides={"parts.coil.core_law": "soft_iron"}, stop_time=0.02)
    i, m = ds["coil__current"].values.ravel(), ds["coil__moment"].values.ravel()
    expected = np.array([coil_moment(x, values, "soft_iron") for x in i])
    np.testing.assert_allclose(m, expected, rtol=1e-12, atol=1e-15)
    assert m[-1] < 0.3 * coil_moment(i[-1], values, "paper")  # the point: a quarter of the paper law
    res = cosim.run(
        "guidance",
        overrides={"parts.coil.core_law": "soft_iron", "parts.coil.params.core_residual": "0.49 T"},
        stop_time=0.02,
    )
    extra = float(res["coil__moment"].values.ravel()[-1]) - coil_moment(
        float(res["coil__current"].values.ravel()[-1]), values, "soft_iron"
    )
    assert extra == pytest.approx(0.49 / MU0 * values["core_volume"], rel=1e-3)
