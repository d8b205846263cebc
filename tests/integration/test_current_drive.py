"""The current-driven coil (docs/physics.md, "Current-controlled driver") in a co-simulation: the paper's constant 0.41 A held on the
long_hold scene, the driver's voltage ceiling, the thermal-omission bound, the cut policy and the
scene keys (docs/scenes.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from cosim_models.coil import resistance

import cosim
from cosim import cli
from cosim.assembly.builder import assemble
from cosim.config import params
from cosim.config import scene as scene_mod
from cosim.errors import CosimError, InputError
from cosim.parts.coil import current_drive_bound
from cosim.schedule import optimise as schedule
from cosim.schedule.replay import attach_schedule

I_REF = 0.41  # [A], the paper's constant current
CURRENT = {  # the long_hold coil behind a current driver (the scene's voltage removed)
    "parts.coil.drive": "current",
    "parts.coil.current": "0.41 A",
    "parts.coil.voltage": "",
    # the scene's rtol 1e-6 leaves the winding 0.04 K cool after 1400 macro steps (0.35 s late at
    # class B); 1e-10 makes the integration error negligible against the driver's own effects
    "master.rtol": 1e-10,
}
T_CLASS_B = 403.15  # [K]


@pytest.fixture(scope="module")
def coil():
    return params.load("paper_coil", "coil").values


def _ideal(c, t):  # type: ignore[no-untyped-def]
    """Winding rise [K] under an ideal 0.41 A (linear heat balance, T_amb = 20 degC = T_ref)."""
    a = c["R20"] * I_REF**2
    lam = 1 / c["R_th"] - a * c["alpha"]
    return a / lam * (1 - np.exp(-np.asarray(t) * lam / c["C_th"]))


def _crossing(t, y, level):  # type: ignore[no-untyped-def]
    k = int(np.argmax(y > level))
    assert k > 0 and y[k] > level
    return float(t[k - 1] + (t[k] - t[k - 1]) * (level - y[k - 1]) / (y[k] - y[k - 1]))


def test_constant_current_crosses_class_b_when_the_scheduler_baseline_does(coil):
    """With a 30 V ceiling the driver holds 0.41 A all along; the winding passes 130 degC when the
    scheduler's ideal-current baseline (cosim schedule long_hold, baseline "paper") says."""
    ocp = schedule.prepare(scene_mod.load("long_hold"))
    _, base = schedule.baselines(ocp, schedule.samples_per_interval(ocp))["paper"]
    t_base = _crossing(base.time, base.z[ocp.z("temperature")], T_CLASS_B)
    lam = 1 / coil["R_th"] - coil["R20"] * I_REF**2 * coil["alpha"]
    t_star = -coil["C_th"] / lam * math.log(1 - (T_CLASS_B - coil["T_amb"]) / float(_ideal(coil, np.inf)))
    assert t_base == pytest.approx(t_star, abs=0.01)  # 724.5 s

    ds = cosim.run("long_hold", overrides={**CURRENT, "parts.coil.voltage_max": "30 V"}, stop_time=800)
    assert ds.attrs["status"] == "ok" and ds.attrs["limit_violated"] == 1
    t, T = ds["time"].values, ds["coil__temperature"].values
    # the finite bandwidth only delays the current by ~1/ω_c = 0.16 ms: 0.01 s is ample
    assert _crossing(t, T, T_CLASS_B) == pytest.approx(t_base, abs=0.01)
    # the flag is raised at the first communication point past it (macro step 0.5 s)
    t_flag = json.loads(ds.attrs["events"])["limit_violated:coil.temperature_margin"]
    assert 0.0 <= t_flag - t_base < 0.5 + 1e-9
    late = t > 0.01
    np.testing.assert_allclose(ds["coil__current"].values[late], I_REF, rtol=1e-6)
    # the saturated start (0.41 A / (30 V / L) = 0.68 ms) costs the winding about 1.4e-4 K
    np.testing.assert_allclose(T[late] - coil["T_amb"], _ideal(coil, t[late]), rtol=1e-6, atol=3e-4)
    # the driver applies what the winding needs: R(T) i_ref, below its ceiling
    np.testing.assert_allclose(
        ds["coil__voltage"].values[late], ds["coil__resistance"].values[late] * I_REF, rtol=1e-6
    )


def test_a_12_volt_ceiling_lets_the_current_fall_once_r_i_exceeds_it(coil):
    """R(T) 0.41 A reaches 12 V at 63.4 degC (t = 238.5 s on the ideal curve); from then on the
    driver sits on its ceiling and the current is 12 V / R(T) (L di/dt is negligible)."""
    ds = cosim.run("long_hold", overrides={**CURRENT, "parts.coil.voltage_max": "12 V"}, stop_time=600)
    t = ds["time"].values
    i, V, R = (ds[f"coil__{k}"].values for k in ("current", "voltage", "resistance"))
    dT_sat = (12.0 / (I_REF * coil["R20"]) - 1.0) / coil["alpha"]  # T_amb = T_ref = 20 degC
    lam = 1 / coil["R_th"] - coil["R20"] * I_REF**2 * coil["alpha"]
    t_sat = -coil["C_th"] / lam * math.log(1 - dT_sat / float(_ideal(coil, np.inf)))
    assert t_sat == pytest.approx(238.5, abs=0.1)
    k = int(np.argmax((t > 1.0) & (i < I_REF * (1 - 1e-6))))
    assert t_sat <= t[k] < t_sat + 0.5 + 1e-9  # the first communication point past saturation
    sat = t > t_sat + 1.0
    assert np.all(V[sat] == 12.0)
    np.testing.assert_allclose(i[sat], 12.0 / R[sat], rtol=1e-5)
    assert float(i[-1]) < 0.9 * I_REF  # the hold current has dropped by more than 10 %
    before = (t > 0.01) & (t < t_sat - 1.0)
    np.testing.assert_allclose(i[before], I_REF, rtol=1e-6)
    assert np.all(V[before] < 12.0)


def test_thermal_omission_bound_of_a_current_drive(coil):
    """The bound is the ideal-current curve when the ceiling does not bind, and covers the run."""
    for t in (1.0, 100.0, 724.5):
        rise, drift = current_drive_bound(coil, I_REF, 30.0, t)
        assert rise == pytest.approx(float(_ideal(coil, t)), rel=1e-9)
        assert drift == pytest.approx(coil["alpha"] * rise, rel=1e-12)
    # a ceiling below R(T_amb) i_ref caps the current at V_max / R(T_amb), hence the power
    rise_low, _ = current_drive_bound(coil, I_REF, 5.0, 100.0)
    assert (
        rise_low
        < current_drive_bound(
            coil, 5.0 / resistance(coil["T_amb"], coil["R20"], coil["alpha"]) * 1.01, 30.0, 100.0
        )[0]
    )
    # thermal = "auto" keeps the state for the hold, omits it for a 10 ms run
    auto = {**CURRENT, "parts.coil.voltage_max": "30 V", "parts.coil.thermal": "auto"}
    long = assemble(scene_mod.load("long_hold", auto), stop_time=800)
    assert long.omitted_parts == []
    short = assemble(scene_mod.load("long_hold", auto), stop_time=0.01)
    assert short.omitted_parts == ["coil.thermal_state"]
    record = short.omission_bounds["coil.thermal_state"]
    assert record["temperature_rise_bound_K"] == pytest.approx(float(_ideal(coil, 0.01)), rel=1e-9)
    for a in (long, short):
        for u in a.units:
            u.close()


def test_cut_zeroes_the_current_setpoint(coil):
    """A tiny thermal capacity crosses class B in ~0.3 s; the cut sets i_ref = 0 and the driver
    pulls the current to zero (first at -V_max, then with the bandwidth ω_c)."""
    hot = {
        **CURRENT,
        "parts.coil.voltage_max": "30 V",
        "parts.coil.params.C_th": "0.01 J/K",
        "parts.coil.limit_policy": "cut",
        "master.step": "5 ms",
    }
    ds = cosim.run("long_hold", overrides=hot, stop_time=0.6)
    t_cut = json.loads(ds.attrs["events"])["driver_cut:coil"]
    assert 0.1 < t_cut < 0.5
    t, i = ds["time"].values, ds["coil__current"].values
    assert np.all(np.abs(i[t > t_cut + 0.01]) < 1e-9 * I_REF)
    assert float(ds["coil__voltage"].values[-1]) == pytest.approx(0.0, abs=1e-9)


def test_scene_keys_of_the_current_drive():
    def err(over):  # type: ignore[no-untyped-def]
        with pytest.raises(InputError) as exc:
            scene_mod.load("long_hold", over)
        msg = str(exc.value)
        assert "\n" not in msg
        return msg

    no_current = {k: v for k, v in CURRENT.items() if k != "parts.coil.current"}
    assert "parts.coil.current" in err({**no_current, "parts.coil.voltage_max": "30 V"})
    assert "parts.coil.voltage_max" in err(CURRENT)
    msg = err({**CURRENT, "parts.coil.voltage": "10 V", "parts.coil.voltage_max": "30 V"})
    assert "parts.coil.voltage" in msg and "drive" in msg
    assert "parts.coil.voltage_max" in err({"parts.coil.voltage_max": "30 V"})  # a voltage drive
    assert "parts.coil.driver_bandwidth" in err(
        {**CURRENT, "parts.coil.voltage_max": "30 V", "parts.coil.driver_bandwidth": "1 s"}
    )
    assert "parts.coil.voltage" in err({"parts.coil.voltage": ""})  # removed, voltage drive
    # the bandwidth default (2 pi x 1 kHz) and units
    sc = scene_mod.load("long_hold", {**CURRENT, "parts.coil.voltage_max": "30 V"})
    assert sc.parts["coil"]["driver_bandwidth"] == pytest.approx(2 * math.pi * 1e3, rel=1e-12)
    sc = scene_mod.load(
        "long_hold", {**CURRENT, "parts.coil.current": "410 mA", "parts.coil.voltage_max": "30 V"}
    )
    assert sc.parts["coil"]["current"] == pytest.approx(I_REF, rel=1e-12)


def test_cli_runs_a_current_drive_and_refuses_a_schedule_on_it(tmp_path, capsys):
    sets = ["--set", "parts.coil.drive=current", "--set", "parts.coil.current=0.41 A"]
    sets += ["--set", "parts.coil.voltage=", "--set", "parts.coil.voltage_max=30 V"]
    out = tmp_path / "o.h5"
    assert cli.main(["run", "long_hold", *sets, "--stop-time", "2", "--out", str(out)]) == 0
    assert cli.main(["run", "long_hold", *sets[:6], "--stop-time", "2"]) == 2  # no voltage_max
    assert "parts.coil.voltage_max" in capsys.readouterr().err
    capsys.readouterr()
    assert cli.main(["schedule", "long_hold", *sets]) == 2  # the OCP's control is the coil voltage
    err = capsys.readouterr().err
    assert "coil.voltage" in err and "current_setpoint" in err and err.count("\n") == 1
    a = assemble(scene_mod.load("long_hold", {**CURRENT, "parts.coil.voltage_max": "30 V"}), stop_time=2)
    try:
        with pytest.raises(CosimError, match='drive is "current"'):
            attach_schedule(a, None, "coil")  # type: ignore[arg-type]
    finally:
        for u in a.units:
            u.close()
