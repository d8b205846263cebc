"""The Newton update of the master's coupling iteration (docs/numerics.md, "Iterated coupling").

With the coupling residual ``R = G(Y(U*)) - U*`` the Newton step solves
``(G_Y S - I) ΔU = -R``: ``G_Y = ∂G/∂Y`` is the network Jacobian (CasADi AD of the algebraic
units, chained in evaluation order; :func:`network_jacobian`) and ``S = ∂Y/∂U*`` the units'
step-map sensitivities (:meth:`cosim.units.protocol.Unit.step_sensitivity`), reused while the
iteration converges fast.  The loop that calls :func:`update` is
:meth:`cosim.master.master.Master._iterate`, which owns the units' states.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cosim.master.master import Master
    from cosim.units import Unit


def network_jacobian(m: Master) -> np.ndarray:
    """``∂G/∂Y`` at the current network values of ``m`` (chain rule through the algebraic units):
    shape ``(len(U), len(Y))``."""
    ny = len(m._Y)
    d: dict[str, np.ndarray] = {}

    def input_rows(unit: Unit) -> np.ndarray:
        J = np.zeros((unit.n_inputs, ny))
        for dst, src, sl in m._sources[unit.name]:
            if src in m._yslice:  # a stateful unit: identity on its slice of Y
                ys = m._yslice[src]
                J[np.arange(unit.n_inputs)[dst], np.arange(ys.start, ys.stop)[sl]] = 1.0
            elif src in d:  # an algebraic unit
                J[dst] = d[src][sl]
            # constants: zero rows
        return J

    for unit in m.algebraic:
        d[unit.name] = unit.jacobian() @ input_rows(unit)  # type: ignore[attr-defined]
    return np.vstack([input_rows(u) for u in m.stateful]) if m.stateful else np.zeros((0, ny))


def update(
    m: Master,
    t: float,
    h: float,
    k: int,
    inv: np.ndarray,
    Ustar: np.ndarray,
    Ucons: np.ndarray,
    slow: bool,
) -> np.ndarray:
    """``U* - (G_Y S - I)^{-1} (G(Y) - U*)`` for the step ``[t, t + h]`` of ``m`` (input
    polynomials of ``k`` past points, inverse Vandermonde ``inv``); ``S`` is reused while Newton
    converges fast (``slow`` false) and the step and polynomial basis are the same."""
    GY = network_jacobian(m)
    key = (h, inv.tobytes())
    if m._S is None or m._S[0] != key or slow:
        past = m._hist[-k:][::-1] if k else []
        S = np.zeros((len(m._Y), len(m._U)))
        for unit in m.stateful:
            us, ys = m._uslice[unit.name], m._yslice[unit.name]
            poly = m._poly(t, h, inv, Ustar[us], [p[2][us] for p in past])
            S[ys, us] = unit.step_sensitivity(t, h, poly)
        m._S = (key, S)
        m._n.jacobian_updates += 1
    J = GY @ m._S[1] - np.eye(len(m._U))
    try:
        delta = np.linalg.solve(J, Ucons - Ustar)
    except np.linalg.LinAlgError:
        delta = -(Ucons - Ustar)  # singular: fall back to a fixed-point update
    return Ustar - delta


__all__ = ["network_jacobian", "update"]
