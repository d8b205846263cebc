"""Backend-neutral 3-vector helpers.

The physics functions are written once against these helpers and run on both
numpy arrays (vectorised, components along the leading axis: shape ``(3, ...)``)
and CasADi symbols (column vectors of length 3).  That keeps one source of truth
for the formulas used in the FMUs, in the optimal-control problem and in the
vectorised post-processing (energy maps, threshold solves).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

Vec = Any  # numpy array of shape (3, ...) or casadi SX/MX (3, 1)


def is_symbolic(x: Any) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def comps(v: Vec) -> tuple[Any, Any, Any]:
    return v[0], v[1], v[2]


def stack(x: Any, y: Any, z: Any) -> Vec:
    if any(is_symbolic(c) for c in (x, y, z)):
        return ca.vertcat(x, y, z)
    return np.stack(np.broadcast_arrays(x, y, z))


def dot(a: Vec, b: Vec) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return stack(
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


def scale(s: Any, v: Vec) -> Vec:
    return stack(s * v[0], s * v[1], s * v[2])


def add(*vs: Vec) -> Vec:
    x, y, z = vs[0][0], vs[0][1], vs[0][2]
    for v in vs[1:]:
        x, y, z = x + v[0], y + v[1], z + v[2]
    return stack(x, y, z)


def sqrt(x: Any) -> Any:
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def tanh(x: Any) -> Any:
    return ca.tanh(x) if is_symbolic(x) else np.tanh(x)


def fmax(a: Any, b: Any) -> Any:
    return ca.fmax(a, b) if (is_symbolic(a) or is_symbolic(b)) else np.maximum(a, b)


def where(cond: Any, a: Any, b: Any) -> Any:
    if any(is_symbolic(c) for c in (cond, a, b)):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)
