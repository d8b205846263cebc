"""Building blocks of the master (cosim.core.algorithms): extrapolation, input polynomials, step-map sensitivity."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.core.algorithms import InputPolynomial, PortScale, lagrange_weights, step_map_sensitivity


@pytest.mark.parametrize("n", [1, 2, 3])
def test_lagrange_weights_reproduce_polynomials_of_lower_degree(n):
    nodes = np.array([0.0, -0.7, -1.9][:n])
    rng = np.random.default_rng(n)
    for degree in range(n):
        c = rng.normal(size=degree + 1)
        w = lagrange_weights(nodes, 1.3)
        assert abs(w @ np.polyval(c, nodes) - np.polyval(c, 1.3)) < 1e-12


def test_input_polynomial_passes_through_its_nodes_and_has_the_exact_mean():
    h, t0 = 0.25, 3.0
    sig = np.array([1.0, 0.0, -1.0])
    vals = np.array([[2.0, -1.0], [1.0, 0.5], [3.0, 4.0]])
    p = InputPolynomial.through(t0, h, sig, vals)
    for s, v in zip(sig, vals, strict=True):
        np.testing.assert_allclose(p(t0 + s * h), v, atol=1e-12)
    np.testing.assert_allclose(p.end(), vals[0], atol=1e-12)
    # mean over [t0, t0 + h] against a fine trapezoidal quadrature
    tau = np.linspace(t0, t0 + h, 20001)
    mean = np.trapezoid(np.array([p(x) for x in tau]), tau, axis=0) / h
    np.testing.assert_allclose(p.mean(), mean, atol=1e-9)
    # end_basis: derivative of u(tau) with respect to the end value, at any tau
    d = 1e-3
    q = InputPolynomial.through(t0, h, sig, vals + np.array([[d, 0.0], [0, 0], [0, 0]]))
    for x in (t0, t0 + 0.3 * h, t0 + h):
        expected = np.polyval(p.end_basis[::-1], (x - t0) / h) * d
        assert abs((q(x) - p(x))[0] - expected) < 1e-12


@pytest.mark.parametrize("degree", [0, 1, 2])
def test_step_map_sensitivity_matches_integrating_the_linear_system(degree):
    rng = np.random.default_rng(7 + degree)
    A = rng.normal(size=(3, 3)) - 2 * np.eye(3)
    A[0, 0] = -500.0  # a stiff mode
    B, C, D = rng.normal(size=(3, 2)), rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    h = 0.2
    sig = np.array([1.0, 0.0, -1.0][: degree + 1])
    p = InputPolynomial.through(0.0, h, sig, np.zeros((degree + 1, 2)))
    S = step_map_sensitivity(A, B, C, D, h, p.end_basis)
    ell = lambda s: np.polyval(p.end_basis[::-1], s / h)  # noqa: E731
    for j in range(2):
        e = np.eye(2)[j]
        sol = solve_ivp(
            lambda s, x, e=e: A @ x + B @ e * ell(s),
            (0, h),
            np.zeros(3),
            method="Radau",
            rtol=1e-12,
            atol=1e-14,
        )
        np.testing.assert_allclose(S[:, j], C @ sol.y[:, -1] + D @ e * ell(h), rtol=1e-8, atol=1e-10)


def test_port_scale_normalises_by_the_running_peak_of_each_port():
    sc = PortScale([3, 1], ["m", "N"])
    sc.update(np.array([1.0, -2.0, 0.5, 10.0]))
    assert sc.norm(np.array([0.2, 0.0, 0.0, 0.0])) == pytest.approx(0.1)  # 0.2 / peak 2 of port 0
    assert sc.norm(np.array([0.0, 0.0, 0.0, 1.0])) == pytest.approx(0.1)
    # a candidate larger than the peak sets the scale
    assert sc.norm(np.array([0.0, 0.0, 0.0, 1.0]), np.array([0, 0, 0, 20.0])) == pytest.approx(0.05)
    assert sc.norm(np.zeros(4)) == 0.0


def test_ports_of_the_same_physical_unit_share_their_scale():
    sc = PortScale([1, 1, 1], ["N", "N", "m"])
    sc.update(np.array([4.0, 0.0, 0.1]))
    # the second force port is still zero: it is measured against the first force's peak
    assert sc.norm(np.array([0.0, 0.4, 0.0])) == pytest.approx(0.1)
    assert sc.norm(np.array([0.0, 0.0, 0.01])) == pytest.approx(0.1)
