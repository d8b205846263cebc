"""The monolithic reference, the adaptive master on the guidance scene and `cosim accuracy`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from cosim_models import testsystems

from cosim import cli
from cosim.assembly import builder, results
from cosim.config import scene as scene_mod
from cosim.master import apply_scene_settings
from cosim.verification import accuracy, linear, reference

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def tight_guidance():
    """The guidance scene with its units integrated at rtol 1e-9 (unit integration error << coupling error)."""
    sc = scene_mod.load("guidance", {"master.rtol": 1e-9})
    a = builder.assemble(sc)
    yield sc, a
    for u in a.units:
        u.close()


def test_monolithic_fmu_reference_agrees_with_casadi_integrating_the_same_equations(tight_guidance):
    _, a = tight_guidance
    grid = 5e-4 * np.arange(221)  # 0.11 s: approach, contact at 104.3 ms
    fmu = reference.from_assembly(a, grid, 1e-10, "fmu")
    cas = reference.from_assembly(a, grid, 1e-10, "casadi")
    keys = accuracy.compared_keys(a)
    err, where = accuracy.error(fmu.outputs, fmu.time, cas, keys)
    assert err < 1e-6, where  # both at rtol 1e-10; measured 1e-8
    ct = results.contact_time(grid, fmu.outputs["magnetics.gap_coil_target"][:, 0])
    assert ct == pytest.approx(
        results.contact_time(grid, cas.outputs["magnetics.gap_coil_target"][:, 0]), abs=1e-7
    )


def test_monolithic_reference_of_the_split_oscillator_is_its_analytic_solution():
    osc = linear.Oscillator(lam=0.5, omega=2 * np.pi, x10=1.0, x20=-0.4)
    units = linear.units(osc)
    grid = 0.01 * np.arange(101)
    pa, pb = testsystems.oscillator_parameters(osc.lam, osc.omega)
    blocks = {
        "a": testsystems.first_order(pa["a"], pa["b"], pa["c"], osc.x10),
        "b": testsystems.first_order(pb["a"], pb["b"], pb["c"], osc.x20),
    }
    exact = osc.solution(grid)
    for ref in (
        reference.monolithic_fmu(units, linear.CONNECTIONS, {}, grid, 1e-11),
        reference.monolithic_casadi(units, linear.CONNECTIONS, {}, blocks, grid, 1e-11),
    ):
        got = np.column_stack([ref.outputs["a.y"][:, 0], ref.outputs["b.y"][:, 0]])
        assert np.max(np.abs(got - exact)) < 1e-8, ref.method


def test_adaptive_master_meets_its_tolerance_against_the_reference_on_the_guidance_approach(tight_guidance):
    # the approach phase (0-60 ms: the coil current rises, the tip starts to move); past it the
    # magnetic attraction amplifies every error (docs/numerics.md) and the tolerance is a local one
    sc, a = tight_guidance
    base = apply_scene_settings(dataclasses.replace(a.settings), sc.master)
    grid = 1e-3 * np.arange(61)
    ref = reference.from_assembly(a, grid, 1e-10)
    keys = accuracy.compared_keys(a)
    for tol in (1e-2, 1e-3):
        st = dataclasses.replace(
            base, stop_time=0.06, step=1e-3, extrapolation=1, adaptive=True, tolerance=tol
        )
        r = accuracy._run(a, st)
        assert r.status == "ok", r.message
        err, where = accuracy.error(r.outputs, r.time, ref, keys)
        assert err <= tol, (tol, err, where)
        assert r.stats["rejected_steps"] >= 1 and r.stats["smallest_step"] < 1e-3


def test_adaptive_master_with_global_tolerance_meets_it_against_the_reference_through_contact():
    # the whole guidance approach, impact and rest (contact at 104.3 ms), the scene's own unit rtol
    # (the passes tighten it); local control misses these tolerances by 1.8x and 2.5x (docs/numerics.md)
    sc = scene_mod.load("guidance")
    a = builder.assemble(sc)
    try:
        base = apply_scene_settings(dataclasses.replace(a.settings), sc.master)
        ref = reference.from_assembly(a, 1e-3 * np.arange(151), 1e-10)
        keys = accuracy.compared_keys(a)
        for tol in (1e-2, 3e-3):
            st = dataclasses.replace(
                base, stop_time=0.15, step=1e-3, extrapolation=1, adaptive=True, tolerance=tol
            )
            st.tolerance_control = "global"
            r = accuracy._run(a, st)
            assert r.status == "ok" and r.stats["global_tolerance_met"] == 1, r.message
            err, where = accuracy.error(r.outputs, r.time, ref, keys)
            assert err <= r.stats["global_error_estimate"] <= tol, (tol, err, where)  # measured 5e-4, 1.2e-3
            assert results.contact_time(
                r.time, r.outputs["magnetics.gap_coil_target"][:, 0]
            ) == pytest.approx(
                results.contact_time(ref.time, ref.outputs["magnetics.gap_coil_target"][:, 0]), abs=1e-3
            )
    finally:
        for u in a.units:
            u.close()


def test_extrapolation_reduces_the_coupling_error_on_the_guidance_approach(tight_guidance):
    sc, a = tight_guidance
    base = apply_scene_settings(dataclasses.replace(a.settings), sc.master)
    grid = 5e-4 * np.arange(121)
    ref = reference.from_assembly(a, grid, 1e-10)
    keys = accuracy.compared_keys(a)
    errs = {}
    for alg, k in (("jacobi", 0), ("gauss-seidel", 0), ("gauss-seidel", 1)):
        r = accuracy._run(a, dataclasses.replace(base, algorithm=alg, extrapolation=k, stop_time=0.06))
        errs[(alg, k)] = accuracy.error(r.outputs, r.time, ref, keys)[0]
    assert errs[("gauss-seidel", 0)] <= errs[("jacobi", 0)]
    assert errs[("gauss-seidel", 1)] < 0.8 * errs[("gauss-seidel", 0)]  # measured 0.6


def test_cosim_accuracy_writes_dataset_plot_and_table(tmp_path, capsys):
    out = tmp_path / "acc.h5"
    code = cli.main(
        [
            "accuracy",
            "guidance",
            "--stop-time",
            "0.01",
            "--steps",
            "1e-3,5e-4",
            "--algorithms",
            "jacobi:x0,gauss-seidel:x1,gauss-seidel:x1:adaptive,gauss-seidel:x1:global",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "observed order" in text and "reference error" in text
    ds = results.read(out)
    assert ds["error"].dims == ("algorithm", "macro_step") and ds["wall_time"].dims == (
        "algorithm",
        "macro_step",
    )
    assert list(ds["algorithm"].values) == [
        "jacobi x0",
        "gauss-seidel x1",
        "adaptive gauss-seidel x1",
        "adaptive gauss-seidel x1 global",
    ]
    np.testing.assert_allclose(ds["macro_step"].values, [1e-3, 5e-4])
    assert accuracy.finite(ds) and (ds["error"].values > 0).all() and (ds["wall_time"].values > 0).all()
    # the reference's own error (rtol 1e-8 vs 1e-10) is well below every coupling error (the global
    # row reaches 2.5e-5 here, the others 1e-4 and more)
    assert float(ds["reference_error"]) < 1e-1 * float(ds["error"].min())
    # halving the step reduces the error of the fixed-step algorithms
    fixed = ds["error"].sel(algorithm=["jacobi x0", "gauss-seidel x1"]).values
    assert (fixed[:, 1] < fixed[:, 0]).all()
    assert out.with_suffix(".png").stat().st_size > 10_000
    md = out.with_suffix(".md").read_text()
    assert "| algorithm | observed order | error / tolerance (adaptive) |" in md and "gauss-seidel x1" in md
    for var in ds.data_vars.values():
        assert "units" in var.attrs and "long_name" in var.attrs
    # the adaptive rows control their error; a fixed-step row may carry status 'inaccurate' (its coupling
    # error estimate above master.accuracy: jacobi x0 at 1 ms over the first 10 ms, docs/reliability.md)
    assert (
        ds["status"].sel(algorithm=["adaptive gauss-seidel x1", "adaptive gauss-seidel x1 global"]) == "ok"
    ).all()
    assert set(ds["status"].values.ravel()) <= {"ok", "inaccurate"}
    # the observed order of a fixed-step row is the slope of log error over log mean step
    for a in ("jacobi x0", "gauss-seidel x1"):
        e, h = ds["error"].sel(algorithm=a).values, ds["mean_step"].sel(algorithm=a).values
        slope = np.log(e[1] / e[0]) / np.log(h[1] / h[0])
        assert float(ds["order"].sel(algorithm=a)) == pytest.approx(slope, rel=1e-9)
