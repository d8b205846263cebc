"""``cosim magnetics compare`` and the finite-law rerun of the guidance scene (docs/magnetics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr
from cosim_models import finite as fin

from cosim import cli
from cosim.analysis import magnetics_compare
from cosim.assembly import results

COARSE = fin.Mesh(magnet_cells=8, core_cells=8, loop_segments=12)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    ds = magnetics_compare.compare(
        distances=np.array(magnetics_compare.TABLE_DISTANCES + (0.1,)),
        mesh=COARSE,
        tilts=np.radians([0.0, 30.0, 60.0]),
    )
    return ds


def test_dataset_describes_itself_and_round_trips(small, tmp_path):
    for name, var in small.data_vars.items():
        assert var.attrs["units"] and var.attrs["long_name"], name
    path = results.write(small, tmp_path / "cmp.h5")
    back = results.read(path)
    assert np.allclose(
        back["force_finite"].values, small["force_finite"].values, equal_nan=True, rtol=0, atol=0
    )
    assert back.attrs["coil_current_A"] == pytest.approx(magnetics_compare.NOMINAL_CURRENT)


def test_finite_values_are_missing_exactly_where_the_bodies_overlap(small):
    touching = small["touching"].values
    d = small["distance"].values[None, None, :]
    missing = np.isnan(small["force_finite"].values[..., 0])
    assert np.array_equal(missing, d < touching * (1 - 1e-9))
    # coil-N52 on the axis touch at 10 + 2.5 mm: 5 and 10 mm are inside each other
    axial = small.sel(pair="coil-N52", configuration="axial")
    assert float(axial["touching"].values[0]) == pytest.approx(0.0125, rel=1e-9)


def test_dipole_error_decays_like_the_inverse_square_of_the_distance(small):
    """Far field: the relative error of the dipole force times d² tends to a constant (leading correction)."""
    sel = small.sel(pair="N52-N52", configuration="axial")
    d = sel["distance"].values
    err = sel["force_error"].values
    k40, k60, k100 = (int(np.argmin(np.abs(d - x))) for x in (0.04, 0.06, 0.1))
    scaled = err * d**2
    assert scaled[k100] == pytest.approx(scaled[k60], rel=0.1)
    assert np.all(np.diff(err[k40:]) < 0)  # monotone decay from 40 mm on


def test_markdown_table_has_a_row_per_pair_pose_and_quantity(small):
    table = magnetics_compare.markdown_table(small)
    lines = table.strip().splitlines()
    assert lines[0].count("mm") == len(magnetics_compare.TABLE_DISTANCES)
    force_rows = [line for line in lines if "| force |" in line]
    assert len(force_rows) == len(small["pair"]) * len(small["configuration"])
    row = next(line for line in force_rows if line.startswith("| coil-N52 | axial |"))
    cells = [c.strip() for c in row.strip("|").split("|")][3:]
    assert cells[:2] == ["overlap", "overlap"]
    k60 = int(np.argmin(np.abs(small["distance"].values - 0.06)))
    expected = float(small.sel(pair="coil-N52", configuration="axial")["force_error"].values[k60])
    assert cells[-1] == f"{100 * expected:.1f} %"


def test_cli_writes_dataset_plot_and_table(tmp_path, monkeypatch, capsys):
    full = magnetics_compare.compare

    def quick() -> xr.Dataset:  # the CLI's wiring, on a few distances and a coarse mesh
        return full(distances=np.array([0.012, 0.03, 0.06]), mesh=COARSE, tilts=np.radians([0.0, 45.0]))

    monkeypatch.setattr(magnetics_compare, "compare", quick)
    out = tmp_path / "m.h5"
    assert cli.main(["magnetics", "compare", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| coil-N52 | axial | force |" in printed
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert set(ds["pair"].values) == {"coil-N52", "coil-coil", "N52-N52"}
    ds.close()
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert "| pair | pose | quantity |" in out.with_suffix(".md").read_text()


@pytest.mark.slow
def test_guidance_with_the_finite_law():
    """Direct and map modes agree on the time to contact; the stronger near-field pull makes it earlier."""
    run = magnetics_compare.rerun_scene(
        "guidance", stop_time=0.11, map_grid=(6, 5, 4, 4), mesh=fin.Mesh(magnet_cells=27), loops=8
    )
    modes = run["modes"]
    assert all(rec["status"] == "ok" for rec in modes.values())
    ct = {k: rec["contact_time"] for k, rec in modes.items()}
    assert all(math.isfinite(v) for v in ct.values())
    assert abs(ct["map"] - ct["direct"]) < 0.01 * ct["direct"]
    assert ct["direct"] < ct["dipole"]
    assert min(modes["map"]["coverage"].values()) > 0.95  # the finite run stays in the dipole run's box
    assert (
        modes["direct"]["touch_time"] <= ct["direct"]
    )  # real bodies touch before the centre-distance contact


@pytest.mark.slow
def test_scene_law_finite_runs_and_differs_from_the_dipole_near_field():
    import cosim

    fin = cosim.run("guidance", stop_time=0.01, overrides={"parts.magnetics.law": "finite"})
    dip = cosim.run("guidance", stop_time=0.01)
    assert fin.attrs["status"] == "ok", fin.attrs["message"]
    f_fin = np.linalg.norm(fin["magnetic_force"].values[-1])
    f_dip = np.linalg.norm(dip["magnetic_force"].values[-1])
    # at 27 mm the coil-N52 pair is in the dipole model's near field: more than 5 % apart, same order
    assert 0.05 < abs(f_fin / f_dip - 1) < 0.5
