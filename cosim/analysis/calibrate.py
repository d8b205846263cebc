"""Calibration of the lateral finger stiffness on the abduction scene (docs/physics.md, "Pneumatic finger chain"; paper §IV).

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

from scipy.optimize import brentq

from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.errors import CosimError
from cosim.parts.finger import equilibrium_stability, pair_equilibrium


def calibrate_lateral_stiffness(
    scene: str = "abduction", target: float = 0.043, bracket: tuple[float, float] = (0.05, 5.0)
) -> dict[str, float]:
    """``k_lat`` [N·m/rad] for which the scene's static tip distance is ``target`` [m]."""
    assembly = builder.assemble(scene_mod.load(scene))

    def miss(k: float) -> float:
        return pair_equilibrium(assembly, k)[0] - target

    lo, hi = bracket
    f_lo, f_hi = miss(lo), miss(hi)
    if f_lo * f_hi > 0:
        raise CosimError(
            f"no lateral stiffness in [{lo:g}, {hi:g}] N.m/rad gives a tip distance of {target * 1e2:g} cm "
            f"(got {(f_lo + target) * 1e2:.2f} cm and {(f_hi + target) * 1e2:.2f} cm)"
        )
    k = brentq(miss, lo, hi, xtol=1e-10, rtol=1e-10)
    return {"k_lat": k, "tip_distance": miss(k) + target, "target": target}


__all__ = ["calibrate_lateral_stiffness", "equilibrium_stability"]
