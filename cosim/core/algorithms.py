"""Numerical building blocks of the co-simulation master (docs/numerics.md).

* :class:`InputPolynomial`: the input signal of one unit over one macro step
  ``[t, t + h]``, a polynomial in ``σ = (τ - t) / h`` that passes through the
  coupling values at the nodes (the end point ``σ = 1`` and earlier
  communication points ``σ ≤ 0``).  Degree 0 is the zero-order hold.
* :func:`lagrange_weights`: the weights that extrapolate (or interpolate)
  values known at some times to another time.
* :func:`step_map_sensitivity`: ``∂x(t+h)/∂u_end`` of a linear(ised) unit
  ``x' = A x + B u(τ)`` whose input is a polynomial, computed exactly with one
  matrix exponential of an augmented system (used by the Newton coupling).
* :class:`PortScale`: running peak magnitudes per physical unit, the scale of
  every normalised error in the master (coupling residual, error estimates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

COUPLINGS = ("explicit", "fixed-point", "newton")
ERROR_ESTIMATES = ("doubling", "predictor")


def _vandermonde(nodes: np.ndarray) -> np.ndarray:
    return np.vander(nodes, len(nodes), increasing=True)


def lagrange_weights(nodes: np.ndarray, target: float) -> np.ndarray:
    """Weights ``w`` with ``p(target) = Σ w_i p(nodes_i)`` for every polynomial of degree < len(nodes)."""
    nodes = np.asarray(nodes, dtype=float)
    w = np.ones(len(nodes))
    for i, a in enumerate(nodes):
        for j, b in enumerate(nodes):
            if i != j:
                w[i] *= (target - b) / (a - b)
    return w


@dataclass
class InputPolynomial:
    """``u(τ) = Σ_j coeffs[j] σ^j`` with ``σ = (τ - t_start) / h``, for ``τ`` in ``[t_start, t_start + h]``.

    ``coeffs`` has shape ``(degree + 1, n)``.  ``end_basis`` are the monomial
    coefficients (in σ) of the Lagrange basis polynomial of the end node
    ``σ = 1``: the derivative of ``u(τ)`` with respect to the end value.
    """

    t_start: float
    h: float
    coeffs: np.ndarray
    end_basis: np.ndarray

    @classmethod
    def through(cls, t_start: float, h: float, sigmas: np.ndarray, values: np.ndarray) -> InputPolynomial:
        """The polynomial through ``values[i]`` at ``σ = sigmas[i]`` (``sigmas[0]`` must be the end node 1)."""
        inv = np.linalg.inv(_vandermonde(np.asarray(sigmas, dtype=float)))
        return cls(t_start, h, inv @ np.asarray(values, dtype=float), inv[:, 0].copy())

    @classmethod
    def constant(cls, t_start: float, h: float, value: np.ndarray) -> InputPolynomial:
        return cls(t_start, h, np.asarray(value, dtype=float)[None, :], np.ones(1))

    @property
    def degree(self) -> int:
        return len(self.coeffs) - 1

    def __call__(self, tau: float) -> np.ndarray:
        s = (tau - self.t_start) / self.h
        out = self.coeffs[-1].copy()
        for c in self.coeffs[-2::-1]:
            out = out * s + c
        return out

    def end(self) -> np.ndarray:
        return self.coeffs.sum(axis=0)

    def mean(self) -> np.ndarray:
        """Mean over the step: the constant input with the same integral (what a unit that cannot
        follow a time-varying input is given)."""
        k = np.arange(1, len(self.coeffs) + 1, dtype=float)
        return (self.coeffs / k[:, None]).sum(axis=0)


def step_map_sensitivity(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, h: float, end_basis: np.ndarray
) -> np.ndarray:
    """``∂y(t+h)/∂u_end`` for ``x' = A x + B u(τ)``, ``y = C x + D u``, ``u(τ) = ℓ(σ) u_end + ...``.

    ``ℓ(σ) = Σ_j end_basis[j] σ^j`` (degree ≤ 2).  With ``w_j = σ^j`` as
    auxiliary states (``dw_0/dτ = 0``, ``dw_1/dτ = w_0/h``, ``dw_2/dτ = 2 w_1/h``) the
    sensitivity ``v = ∂x/∂u_end`` solves ``v' = A v + B Σ_j c_j w_j``, ``v(0) = 0``:
    one exponential of the augmented matrix gives ``v(h)`` exactly, also for stiff ``A``.
    Then ``∂y/∂u_end = C v(h) + D ℓ(1)``.
    """
    nx, nu = B.shape
    d = len(end_basis)
    if nx == 0:
        return D * float(np.sum(end_basis))
    # augmented state [x, w_{d-1}, ..., w_1, w_0]: block upper triangular (scipy's expm is slow
    # on the lower-triangular ordering of the nilpotent part)
    n = nx + d * nu

    def block(j: int) -> slice:  # columns of w_j
        b = nx + (d - 1 - j) * nu
        return slice(b, b + nu)

    M = np.zeros((n, n))
    M[:nx, :nx] = A
    for j, c in enumerate(end_basis):
        M[:nx, block(j)] = B * c
    eye = np.eye(nu)
    for j in range(1, d):  # w_j' = j w_{j-1} / h
        M[block(j), block(j - 1)] = eye * (j / h)
    E = expm(M * h)
    v = E[:nx, block(0)]  # response to w_0(0) = 1 (and w_j(0) = 0 for j > 0)
    return C @ v + D * float(np.sum(end_basis))


class PortScale:
    """Running peak magnitudes of the ports of a stacked vector: the scale of normalised errors.

    Ports are grouped by their physical unit; a port's scale is the largest
    ``|value|`` seen so far among all ports of its group (so a force that is
    still zero is measured against the other forces, not against itself), and
    the normalised size of a difference ``δ`` is ``max_j |δ_j| / scale_j``.
    """

    def __init__(self, sizes: list[int], groups: list[str] | None = None) -> None:
        self.sizes = np.asarray(sizes, dtype=int)
        self.n = int(self.sizes.sum())
        names = list(groups) if groups is not None else [str(k) for k in range(len(sizes))]
        keys = sorted(set(names))
        elem_group = np.repeat(np.array([keys.index(g) for g in names], dtype=int), self.sizes)
        self._perm = np.argsort(elem_group, kind="stable")
        grouped = elem_group[self._perm]
        self._starts = (
            np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]]) if self.n else np.zeros(0, int)
        )
        present = grouped[self._starts] if self.n else np.zeros(0, int)
        self._elem = np.searchsorted(present, elem_group)  # element -> index of its group
        self.peak = np.zeros(self.n)  # running max |value| of every element

    def update(self, v: np.ndarray) -> None:
        np.maximum(self.peak, np.abs(v), out=self.peak)

    def _scale(self, peak: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(peak[self._perm], self._starts)[self._elem]

    def norm(self, delta: np.ndarray, *candidates: np.ndarray) -> float:
        """``max_j |δ_j| / s_j`` with the group peaks so far or of the ``candidates`` (inf if 0)."""
        if self.n == 0:
            return 0.0
        a = np.abs(delta)
        worst = a.max()
        if worst == 0:
            return 0.0
        peak = self.peak
        for c in candidates:
            peak = np.maximum(peak, np.abs(c))
        scale = self._scale(peak)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(a > 0, a / scale, 0.0)
        return float(r.max())


__all__ = [
    "COUPLINGS",
    "ERROR_ESTIMATES",
    "InputPolynomial",
    "PortScale",
    "lagrange_weights",
    "step_map_sensitivity",
]
