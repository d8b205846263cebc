"""The finger's recursive (articulated-body) dynamics against the former formulation.

``cosim_models.finger.recursive_function`` (what the FMU is built from) and
``reference_function`` (``M(q)`` and ``b(q, q')`` as one expression, ``q'' = M⁻¹ b`` by LDL) are
the same equations.  They agree to round-off: the LDL solve of ``M`` loses up to
``cond(M)·ε`` (cond(M) ≈ 7e4 for 8 segments), so the tolerance is ``4·cond(M)·ε`` of the largest
derivative, and 1e-12 for the short chains where ``M`` is well conditioned.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from cosim_models import finger as finger_model

from cosim.config import params

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def values() -> dict[str, float]:
    v = dict(params.load("pneuflex", "finger").values)
    v.update(tip_mass=0.052, base_x=0.01, base_y=-0.02, base_z=0.03, base_yaw=0.7)
    v.update(
        gravity_x=0.5, gravity_y=-1.0, gravity_z=-9.7, axis_local_x=0.0, axis_local_y=0.6, axis_local_z=-0.8
    )
    return v


@pytest.mark.parametrize("n", [1, 2, 8])
def test_recursive_dynamics_equal_the_mass_matrix_formulation(values, n):
    new, old = finger_model.recursive_function(n), finger_model.reference_function(n)
    dyn = finger_model._dynamics(n)
    p = [values[v.name] for v in finger_model.PARAMS]
    rng = np.random.default_rng(n)
    for scale in (0.05, 0.3):  # near the straight finger and well bent, with tip loads
        for _ in range(10):
            x = rng.normal(size=4 * n) * scale
            u = np.concatenate([[rng.uniform(0, 2e4)], rng.normal(size=6)])
            (xa, ya), (xb, yb) = (tuple(np.asarray(z).ravel() for z in f(x, u, p)) for f in (new, old))
            M = np.asarray(dyn(x[: 2 * n], x[2 * n :], u, p)[0])
            tol = max(1e-12, 4 * np.linalg.cond(M) * EPS) if n > 2 else 1e-12
            assert np.max(np.abs(xa - xb)) <= tol * np.max(np.abs(xb))
            assert np.max(np.abs(ya - yb)) <= 1e-12 * np.max(np.abs(yb))  # kinematics and energy


def test_recursive_graph_grows_linearly_in_segments():
    # the segment functions are called n times: the chain's instructions are affine in n (the same
    # count per added segment), the expanded former expression grows about as n^2.2
    size = {n: finger_model.recursive_function(n).n_instructions() for n in (2, 4, 8, 16)}
    per_segment = [(size[b] - size[a]) / (b - a) for a, b in ((2, 4), (4, 8), (8, 16))]
    assert max(per_segment) == min(per_segment)  # measured 41 instructions per segment
    ref = {n: finger_model._dynamics(n).n_nodes() for n in (4, 8)}
    assert ref[8] / ref[4] > 4.0  # measured 4.5


def test_recursive_chain_conserves_energy_without_damping(values):
    # an undamped, unloaded swing integrated by CasADi: the model's own mechanical energy output is
    # conserved to the integrator's tolerance (an independent check of the recursive dynamics)
    n = 3
    v = {**values, "d_flex": 0.0, "d_lat": 0.0}
    f = finger_model.recursive_function(n)
    x = ca.MX.sym("x", 4 * n)
    p = ca.DM([v[k.name] for k in finger_model.PARAMS])
    u = ca.DM.zeros(7)
    xdot, y = f(x, u, p)
    opts = {"reltol": 1e-11, "abstol": 1e-11, "max_num_steps": 200000}
    integ = ca.integrator("swing", "cvodes", {"x": x, "ode": xdot}, 0.0, [0.005, 0.01], opts)
    x0 = np.concatenate([[0.3, -0.2, 0.1], [0.05, 0.0, -0.05], np.zeros(2 * n)])
    xf = np.asarray(integ(x0=x0)["xf"])
    energy = ca.Function("e", [x], [y[-1]])
    e0 = float(energy(x0))
    swing = max(abs(float(energy(xf[:, k])) - e0) for k in range(xf.shape[1]))
    assert swing < 1e-8 * max(abs(e0), 1e-3)
