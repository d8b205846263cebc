"""The soft-iron core law against an independent magnetostatic computation (docs/physics.md,
"Magnet and electromagnet moments"; README, "The electromagnet's core").

The reference is ``magpylib-material-response`` (``pip install magpylib-material-response``):
the paper's core (Ø13 × 20 mm) meshed into cells of susceptibility χ = μ_r − 1 in the exact
field of the winding (200 coaxial current loops of the winding's diameter over its length),
with every cell's demagnetising interaction solved (``apply_demag``).  The core's moment is the
sum of the cells' moments.

* linear range (0.41 A): the reference on refined meshes against the law's
  ``V H_a χ / (1 + N_m χ)``;
* saturation: the same mesh with a nonlinear material ``M(H) = M_s tanh(χ H / M_s)`` solved by
  a damped secant-susceptibility iteration (each cell's χ set to M(H)/H at its own field), at
  0.5, 1 and 2 times the law's saturation scale i_s (the reference on the 72-cell mesh).

Prints a markdown table (the numbers in the README and docs/physics.md).  Takes 20-40 minutes
on a 2-core machine, most of it the nonlinear iterations (``--quick`` skips the 552-cell mesh,
``--saturation`` runs only the saturating cases).
Usage: ``.venv/bin/python benchmarks/core_law_validation.py [--quick | --saturation]``.
"""

from __future__ import annotations

import argparse
import math
import time

import magpylib as magpy
import magpylib_material_response as mmr
import numpy as np
from cosim_models import MU0
from cosim_models.magnetics import coil_moment, soft_iron_constants
from magpylib_material_response.demag import apply_demag
from magpylib_material_response.meshing import mesh_Cylinder

from cosim.config import params

LOOPS = 200
SATURATION_MESH = (6, 2, 6)


def _winding(values: dict[str, float], current: float) -> list[magpy.current.Circle]:
    length, dw = values["length"], 2.0 * math.sqrt(values["area"] / math.pi)
    per_loop = values["turns"] * current / LOOPS
    return [
        magpy.current.Circle(
            current=per_loop, diameter=dw, position=(0, 0, -length / 2 + (k + 0.5) * length / LOOPS)
        )
        for k in range(LOOPS)
    ]


def _cells(values: dict[str, float], mesh: tuple[int, int, int], chi: float) -> magpy.Collection:
    # 0.1 % smaller than the winding so that no cell centre sits on a loop
    core = magpy.magnet.Cylinder(
        polarization=(0, 0, 0), dimension=(values["diameter"] * 0.999, values["length"])
    )
    core.susceptibility = chi
    return mesh_Cylinder(core, mesh)


def reference_moment(values: dict[str, float], current: float, mesh: tuple[int, int, int]) -> float:
    """Core moment [A·m²] of the linear reference at ``current`` [A]."""
    chi = values["core_permeability"] - 1.0
    solved = apply_demag(magpy.Collection(_cells(values, mesh, chi), *_winding(values, current)))
    return (
        sum(
            c.polarization[2] * c.volume
            for c in solved.sources_all
            if isinstance(c, magpy.magnet.Cylinder | magpy.magnet.CylinderSegment)
        )
        / MU0
    )


def reference_saturating(
    values: dict[str, float], current: float, mesh: tuple[int, int, int]
) -> tuple[float, int]:
    """Core moment [A·m²] with the nonlinear material, and the iterations it took."""
    chi0 = values["core_permeability"] - 1.0
    m_s = values["core_saturation"] / MU0
    cells = _cells(values, mesh, chi0)
    n = len(cells.sources_all)
    chis = np.full(n, chi0)
    moment_old = 0.0
    for it in range(1, 60):
        for c, x in zip(cells.sources_all, chis, strict=True):
            c.susceptibility = float(x)
            c.polarization = (0, 0, 0)
        solved = apply_demag(magpy.Collection(cells, *_winding(values, current), override_parent=True))
        mags = [
            c
            for c in solved.sources_all
            if isinstance(c, magpy.magnet.Cylinder | magpy.magnet.CylinderSegment)
        ]
        pol = np.array([c.polarization[2] for c in mags])
        moment = float(sum(p * c.volume for p, c in zip(pol, mags, strict=True)) / MU0)
        centres = np.array([c.centroid for c in mags])
        b = solved.getB(centres)[:, 2]
        h = b / MU0 - pol / MU0  # the cell's internal field H = B/μ0 − M
        h = np.where(np.abs(h) < 1e-9, 1e-9, h)
        secant = m_s * np.tanh(chi0 * h / m_s) / h
        chis = np.exp(0.5 * np.log(chis) + 0.5 * np.log(np.clip(secant, 1e-3, chi0)))  # damped, in log
        if it > 3 and abs(moment - moment_old) < 1e-4 * abs(moment):
            return moment, it
        moment_old = moment
    return moment, it


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="coarse meshes only")
    ap.add_argument("--saturation", action="store_true", help="only the saturating cases")
    args = ap.parse_args()
    mmr.disable_logging()
    values = params.load("paper_coil", "coil").values
    k = soft_iron_constants(values)
    ns = values["turns"] * values["area"]

    def law(i: float) -> float:
        return float(coil_moment(i, values, "soft_iron")) - ns * i

    print(
        "| case | current [A] | mesh (cells) | reference core moment [A·m²] | law [A·m²] | law error | paper law [A·m²] | time [s] |"
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|")
    meshes = [(6, 2, 6), (8, 3, 8)] if args.quick else [(6, 2, 6), (8, 3, 8), (12, 4, 12)]
    meshes = [] if args.saturation else meshes
    for mesh in meshes:
        t0 = time.perf_counter()
        ref = reference_moment(values, 0.41, mesh)
        paper = float(coil_moment(0.41, values, "paper")) - ns * 0.41
        n = len(_cells(values, mesh, 1.0).sources_all)
        print(
            f"| linear | 0.41 | {mesh} ({n}) | {ref:.4f} | {law(0.41):.4f} | {law(0.41) / ref - 1:+.1%} | {paper:.4f} | {time.perf_counter() - t0:.0f} |",
            flush=True,
        )
    i_s = k["core_soft_current_scale"]
    for frac in (0.5, 1.0, 2.0):
        t0 = time.perf_counter()
        i = frac * i_s
        ref, its = reference_saturating(values, i, SATURATION_MESH)
        n = len(_cells(values, SATURATION_MESH, 1.0).sources_all)
        print(
            f"| saturating ({its} it.) | {i:.2f} | {SATURATION_MESH} ({n}) | {ref:.4f} | {law(i):.4f} | {law(i) / ref - 1:+.1%} | – | {time.perf_counter() - t0:.0f} |",
            flush=True,
        )
    print(f"\nM_s V = {k['core_saturation_moment']:.4f} A·m², i_s = {i_s:.3f} A")


if __name__ == "__main__":
    main()
