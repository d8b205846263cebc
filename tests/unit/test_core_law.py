"""The electromagnet's core laws (docs/physics.md, "Magnet and electromagnet moments").

The soft-iron law's pieces against independent computations: the elliptic integrals against
scipy, the demagnetising factor against the volume-averaged closed-form field of a uniformly
magnetised cylinder (magpylib), the winding's mean field against its current loops, the law
against a meshed magnetostatic solution (magpylib-material-response), and the residual memory
of the coil block over a switch-on, switch-off, reversal cycle.
"""

from __future__ import annotations

import math

import casadi as ca
import magpylib as magpy
import numpy as np
import pytest
from cosim_models import MU0
from cosim_models import coil as coil_model
from cosim_models.magnetics import (
    _agm_elliptic,
    coil_moment,
    cylinder_demagnetising_factor,
    nagaoka_coefficient,
    soft_iron_constants,
)
from numpy.polynomial.legendre import leggauss
from scipy.integrate import solve_ivp
from scipy.special import ellipe, ellipk

from cosim.config import params
from cosim.config import scene as scene_mod
from cosim.errors import InputError


@pytest.fixture(scope="module")
def coil() -> dict[str, float]:
    return dict(params.load("paper_coil", "coil").values)


def _volume_average(field, diameter: float, length: float, n: int = 24) -> float:  # type: ignore[no-untyped-def]
    """Mean axial component of ``field(points)`` over a cylinder (Gauss-Legendre in r and z)."""
    xr, wr = leggauss(n)
    r = (xr + 1.0) * diameter / 4.0
    z = xr * length / 2.0
    w = np.outer(wr * diameter / 4.0 * 2.0 * math.pi * r, wr * length / 2.0)
    rr, zz = np.meshgrid(r, z, indexing="ij")
    pts = np.stack([rr.ravel(), np.zeros(rr.size), zz.ravel()], axis=1)
    return float((field(pts)[:, 2] * w.ravel()).sum() / (math.pi * diameter**2 / 4.0 * length))


def test_elliptic_integrals_match_scipy() -> None:
    for m in (0.0, 0.1, 0.3, 0.7, 0.95, 0.999):
        k, e = _agm_elliptic(m)
        assert k == pytest.approx(ellipk(m), rel=1e-14)
        assert e == pytest.approx(ellipe(m), rel=1e-14)


@pytest.mark.parametrize("aspect", [0.25, 20 / 13, 4.0])
def test_demagnetising_factor_is_the_mean_field_of_a_uniform_cylinder(aspect: float) -> None:
    """N_m = -<H_z>/M over the volume, from magpylib's closed-form cylinder field."""
    d = 0.013
    length = aspect * d
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, 1.0), dimension=(d, length))
    mean_h = _volume_average(cyl.getH, d, length)
    assert cylinder_demagnetising_factor(d, length) == pytest.approx(-mean_h * MU0, abs=2e-5)


def test_demagnetising_factor_limits() -> None:
    """Long rod: N_m -> 4D/(3π l) (Nagaoka's K_N -> 1 - 8a/(3π l)); thin disc: N_m -> 1."""
    d = 0.01
    assert cylinder_demagnetising_factor(d, 200 * d) == pytest.approx(4 / (3 * math.pi * 200), rel=2e-3)
    assert 0.99 < cylinder_demagnetising_factor(d, 1e-3 * d) < 1.0


def test_winding_mean_field_over_the_core(coil: dict[str, float]) -> None:
    """K_N N i / l against the volume average of 400 current loops over the enclosed cylinder."""
    n_loops, i = 400, 0.41
    length, dw = coil["length"], 2.0 * math.sqrt(coil["area"] / math.pi)
    loops = magpy.Collection(
        *[
            magpy.current.Circle(
                current=coil["turns"] * i / n_loops,
                diameter=dw,
                position=(0, 0, -length / 2 + (k + 0.5) * length / n_loops),
            )
            for k in range(n_loops)
        ]
    )
    mean_h = _volume_average(loops.getH, 0.99 * dw, length, n=16)
    expected = nagaoka_coefficient(dw, length) * coil["turns"] * i / length
    assert mean_h == pytest.approx(expected, rel=5e-3)


def test_soft_iron_law_linear_range_and_saturation(coil: dict[str, float]) -> None:
    ns = coil["turns"] * coil["area"]
    chi = coil["core_permeability"] - 1.0
    demag = cylinder_demagnetising_factor(coil["diameter"], coil["length"])
    h_per_a = (
        nagaoka_coefficient(2.0 * math.sqrt(coil["area"] / math.pi), coil["length"])
        * coil["turns"]
        / coil["length"]
    )
    slope = coil["core_volume"] * h_per_a * chi / (1.0 + demag * chi)
    i = 1e-4
    assert (coil_moment(i, coil, "soft_iron") - ns * i) / i == pytest.approx(slope, rel=1e-8)
    m_sat = coil["core_saturation"] / MU0 * coil["core_volume"]
    big = 50 * soft_iron_constants(coil)["core_soft_current_scale"]
    assert coil_moment(big, coil, "soft_iron") - ns * big == pytest.approx(m_sat, rel=1e-12)
    assert coil_moment(-0.3, coil, "soft_iron") == -coil_moment(0.3, coil, "soft_iron")
    # the point: at 0.05 A the paper's remanence law gives some twenty times the induced moment
    assert coil_moment(0.05, coil, "paper") / coil_moment(0.05, coil, "soft_iron") > 15.0
    # at the paper's 0.41 A the core is far below saturation (tanh within 0.1 % of linear)
    assert coil_moment(0.41, coil, "soft_iron") - ns * 0.41 == pytest.approx(slope * 0.41, rel=1e-3)


def test_soft_iron_law_against_material_response(coil: dict[str, float]) -> None:
    """The law against a meshed core of χ = μ_r − 1 in the field of the winding's loops.

    The law uses the exact χ = 0 magnetometric factor; a highly permeable cylinder gathers more
    flux towards its midplane, so its effective factor is smaller and the law's moment lower:
    docs/physics.md states -21 % at 176 cells, -22 to -23 % on finer meshes.
    """
    demag = pytest.importorskip(
        "magpylib_material_response.demag", reason="pip install magpylib-material-response"
    )
    meshing = pytest.importorskip("magpylib_material_response.meshing")
    import magpylib_material_response as mmr

    mmr.disable_logging()
    i, n_loops = 0.41, 40
    length, dw = coil["length"], 2.0 * math.sqrt(coil["area"] / math.pi)
    core = magpy.magnet.Cylinder(polarization=(0, 0, 0), dimension=(0.999 * coil["diameter"], length))
    core.susceptibility = coil["core_permeability"] - 1.0
    cells = meshing.mesh_Cylinder(core, (6, 2, 6))
    loops = [
        magpy.current.Circle(
            current=coil["turns"] * i / n_loops,
            diameter=dw,
            position=(0, 0, -length / 2 + (k + 0.5) * length / n_loops),
        )
        for k in range(n_loops)
    ]
    solved = demag.apply_demag(magpy.Collection(cells, *loops))
    magnets = [
        s for s in solved.sources_all if isinstance(s, magpy.magnet.Cylinder | magpy.magnet.CylinderSegment)
    ]
    reference = sum(s.polarization[2] * s.volume for s in magnets) / MU0
    law = coil_moment(i, coil, "soft_iron") - coil["turns"] * coil["area"] * i
    assert -0.30 < law / reference - 1.0 < -0.10
    # and the paper's law is far off the physics: about 3.5 times the reference
    paper = coil_moment(i, coil, "paper") - coil["turns"] * coil["area"] * i
    assert paper / reference > 3.0


def _simulate(block, schedule: list[tuple[float, float]]) -> list[float]:  # type: ignore[no-untyped-def]
    """Moment at the end of each (duration [s], voltage [V]) phase, integrating the block's ODE."""
    p = ca.DM(block.p0)
    x = np.array(block.x0, dtype=float)
    f = block.function
    out_index = [v.name for v in block.outputs].index("moment")
    moments = []
    for duration, voltage in schedule:
        sol = solve_ivp(
            lambda _t, xx, v=voltage: np.asarray(f(xx, [v], p)[0]).ravel(),
            (0.0, duration),
            x,
            method="LSODA",
            rtol=1e-10,
            atol=1e-12,
        )
        x = sol.y[:, -1]
        moments.append(float(f(x, [voltage], p)[1][out_index]))
    return moments


def test_residual_after_switch_off_follows_the_last_current(coil: dict[str, float]) -> None:
    """With the paper's 0.49 T as the residual: on, off (residual kept), reversed, off (reversed)."""
    values = {**coil, "core_residual": 0.49}
    block = coil_model.block(values, thermal=False, core_law="soft_iron")
    assert [v.name for v in block.states] == ["i", "s"]
    residual = 0.49 / MU0 * coil["core_volume"]
    on, off, rev, off2 = _simulate(block, [(0.05, 10.25), (0.05, 0.0), (0.05, -10.25), (0.05, 0.0)])
    i_ss = 10.25 / coil_model.resistance(coil["T_amb"], coil["R20"], coil["alpha"])
    assert on == pytest.approx(coil_moment(i_ss, coil, "soft_iron") + residual, rel=1e-6)
    assert off == pytest.approx(residual, rel=1e-2)  # the smoothed hysteron keeps > 99 %
    assert rev == pytest.approx(-on, rel=1e-6)
    assert off2 == pytest.approx(-off, rel=1e-6)
    # without a residual the switched-off core carries nothing
    plain = coil_model.block(coil, thermal=False, core_law="soft_iron")
    assert abs(_simulate(plain, [(0.05, 10.25), (0.05, 0.0)])[1]) < 1e-9


def test_core_law_is_a_validated_scene_key() -> None:
    with pytest.raises(InputError, match="core_law"):
        scene_mod.load("guidance", {"parts.coil.core_law": "iron"})
    sc = scene_mod.load("guidance", {"parts.coil.core_law": "soft_iron"})
    assert sc.parts["coil"]["core_law"] == "soft_iron"
