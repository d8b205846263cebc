"""Long hold (minutes at contact): the optimal schedule keeps the holding force and the class-B
limit, the paper's constant 0.41 A does not; the FMU co-simulation confirms the prediction."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cosim_models.magnetics import dipole_force, electromagnet_moment
from scipy.optimize import brentq

import cosim
from cosim import cli
from cosim.assembly import results
from cosim.config import params

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def hold():
    ds = cosim.api.schedule("long_hold")
    run = cosim.run("long_hold", schedule=ds)
    return ds, run


@pytest.fixture(scope="module")
def coil():
    return params.load("paper_coil", "coil").values


def _coaxial_force(i, c):
    """Independent: the attraction of the coil at current i and the N52 target, coaxial at 12.5 mm."""
    m = electromagnet_moment(
        i, c["turns"], c["area"], c["core_remanence"], c["core_volume"], c["core_current_scale"]
    )
    n52 = params.load("n52_d10h5", "permanent_magnet").values
    mt = n52["remanence"] / 1.25663706212e-6 * math.pi * (n52["diameter"] / 2) ** 2 * n52["height"]
    f = dipole_force(np.array([0, 0, m]), np.array([0, 0, mt]), np.array([0, 0, 0.0125]))
    return -f[2]


def test_baseline_crosses_class_b_when_the_linear_heat_balance_says(hold, coil):
    """With the current held, C dΔT/dt = a (1 + α ΔT) - ΔT/R_th is linear in ΔT (T_amb = 20 degC):
    ΔT(t) = ΔT_ss (1 - exp(-t/τ)), so the time to reach T_max is known in closed form."""
    ds, _ = hold
    s = json.loads(ds.attrs["settings"])
    a = coil["R20"] * 0.41**2
    lam = 1 / coil["R_th"] - a * coil["alpha"]
    dT_ss, tau = a / lam, coil["C_th"] / lam
    t_star = -tau * math.log(1 - (s["temperature_max"] - coil["T_amb"]) / dT_ss)
    k = list(ds["baseline"].values).index("paper")
    assert float(ds["baseline_class_limit_time"][k]) == pytest.approx(t_star, rel=1e-4)
    assert t_star < s["horizon"]  # the paper's current overheats within the hold ...
    assert float(ds["peak_coil_temperature"]) <= float(ds["temperature_bound"])  # ... the schedule does not
    assert float(ds["baseline_peak_temperature"][k]) > s["temperature_max"]


def test_optimum_holds_the_least_current_that_gives_the_force(hold, coil):
    ds, _ = hold
    s = json.loads(ds.attrs["settings"])
    i_req = brentq(lambda i: _coaxial_force(i, coil) - s["holding_force"], 0.0, 0.5, xtol=1e-12)
    t = ds["time"].values
    i = ds["coil_current"].values[t >= s["ramp"]]
    assert i.min() >= i_req * (1 - 1e-6)  # the force holds from the ramp's end on
    i = ds["coil_current"].values[t > 2 * s["ramp"]]  # (the ramp's own end is a free, cheap choice)
    # the NLP keeps a 1 % force margin (MARGINS): the current sits between i_req and i(1.01 F)
    i_hi = brentq(lambda i: _coaxial_force(i, coil) - 1.011 * s["holding_force"], 0.0, 0.5, xtol=1e-12)
    assert i.min() >= i_req * (1 - 1e-6) and i.max() <= i_hi
    # energy: at least R20 i_req^2 over the hold (R >= R20 above 20 degC), and close to it
    e_low = coil["R20"] * i_req**2 * (s["horizon"] - s["ramp"])
    assert e_low <= float(ds["optimal_energy"]) <= 1.05 * e_low
    assert float(ds["optimal_energy"]) < 0.01 * float(ds["baseline_energy"].sel(baseline="paper"))
    # the baseline's energy series ends at its total and is the integral of its Joule power
    paper = ds.sel(baseline="paper")
    e_t, p_t = paper["baseline_cumulative_energy"].values, paper["baseline_power"].values
    assert e_t[-1] == pytest.approx(float(paper["baseline_energy"]), rel=1e-12)
    trapezoid = np.concatenate([[0.0], np.cumsum(0.5 * (p_t[1:] + p_t[:-1]) * np.diff(t))])
    np.testing.assert_allclose(trapezoid, e_t, rtol=1e-3, atol=1e-3 * e_t[-1])


def test_co_simulation_confirms_the_prediction(hold):
    ds, run = hold
    rep = json.loads(run.attrs["schedule_verification"])
    assert rep["ok"], rep
    s = json.loads(ds.attrs["settings"])
    assert rep["discrepancy"]["temperature"] <= s["temperature_tolerance"]  # 0.05 K (scene)
    c = rep["constraints"]
    assert c["holding_force"]["value"] >= s["holding_force"]
    assert c["temperature_max"]["value"] <= s["temperature_max"] - s["temperature_margin"]
    assert run.attrs["status"] == "ok"


def test_cli_round_trip(tmp_path, capsys):
    out = tmp_path / "lh.h5"
    assert cli.main(["schedule", "long_hold", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "optimal energy" in text and "reaches temperature_max" in text
    ds = results.read(out)
    assert ds.attrs["problem"] == "long_hold" and ds["interval_voltage"].attrs["units"] == "V"
    assert out.with_suffix(".png").exists()
    assert cli.main(["run", "long_hold", "--schedule", str(out), "--out", str(tmp_path / "r.h5")]) == 0
    text = capsys.readouterr().out
    assert "every constraint holds" in text and "largest discrepancy" in text
