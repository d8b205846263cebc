"""Inverse design, the remaining items of issue 18: a boost-then-hold current schedule as a design
variable, the soft-iron core law in the criterion, and object-mass ranges (docs/design.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from cosim_models import coil as coil_model
from cosim_models import magnetics as mag
from cosim_models import winding as wdg
from scipy.integrate import solve_ivp

from cosim.config import params
from cosim.design import driver
from cosim.design import optimise as opt
from cosim.design import search as srch
from cosim.design import spec as spec_mod
from cosim.design import verify as ver
from cosim.errors import CosimError, InputError

ROOT = Path(__file__).resolve().parents[2]
GUIDANCE = ROOT / "designs" / "guidance_capture.toml"

SCHEDULE_SPEC = """
[design]
name = "long_hold"
scene = "guidance"
core_law = "soft_iron"

[region]
offsets = { value = [[25, 10, 4]], unit = "mm" }

[variables]
grades = ["N52"]
magnet_size = "catalogue"
magnet_diameter = { min = 10, max = 10, unit = "mm" }
magnet_height = { min = 5, max = 5, unit = "mm" }
turns = { min = 100, max = 2000 }
wire = "catalogue"
wire_diameter = { min = 0.1, max = 0.5, unit = "mm" }
core_diameter = { min = 5, max = 15, unit = "mm" }
core_length = { min = 8, max = 25, unit = "mm" }
current = { min = 0.02, max = 2.0, unit = "A" }
schedule = "boost_hold"
hold_current = { min = 0.005, max = 3.0, unit = "A" }
boost_time = { min = 0.3, max = 1, unit = "s" }

[constraints]
insulation_class = "B"
hold = { value = 240, unit = "s" }
duty = 1.0
supply_voltage = { value = 24, unit = "V" }
fingertip_mass = { value = 40, unit = "g" }
outer_diameter = { value = 25, unit = "mm" }
length = { value = 25, unit = "mm" }
margin = 0.2

[objective]
optimise = "mass"
"""
SCHEDULE_KEYS = (
    'schedule = "boost_hold"\n',
    'hold_current = { min = 0.005, max = 3.0, unit = "A" }\n',
    'boost_time = { min = 0.3, max = 1, unit = "s" }\n',
)


def _write(tmp_path: Path, name: str, text: str) -> spec_mod.Spec:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return spec_mod.load(path)


def _ode_schedule(
    segments: list[tuple[float, float]], p: dict[str, float], period: float, n: int
) -> list[float]:
    """End temperatures [K] of the segments in the n-th period, integrating the coil's own thermal
    equation (cosim_models.coil.resistance) with scipy."""

    def rhs(_t: float, T: np.ndarray, i: float) -> list[float]:
        R = coil_model.resistance(T[0], p["R20"], p["alpha"])
        return [(R * i**2 - (T[0] - p["T_amb"]) / p["R_th"]) / p["C_th"]]

    T, ends = p["T_amb"], []
    for _ in range(n):
        ends = []
        for i, dt in segments:
            T = solve_ivp(rhs, (0, dt), [T], args=(i,), rtol=1e-11, atol=1e-9).y[0, -1]
            ends.append(float(T))
        off = period - sum(dt for _, dt in segments)
        T = solve_ivp(rhs, (0, off), [T], args=(0.0,), rtol=1e-11, atol=1e-9).y[0, -1]
    return ends


def test_schedule_temperatures_match_the_coil_ode() -> None:
    """A 0.8 A boost for 20 s then 0.3 A for 100 s, every 200 s: the closed form's periodic end
    temperatures against 80 periods of the coil's thermal ODE, to 1e-6 of the rise; one segment
    is the constant-current formula."""
    p = dict(params.load("paper_coil", "coil").values)
    segments = [(0.8, 20.0), (0.3, 100.0)]
    ends, growth = wdg.schedule_temperatures(
        segments, p["R20"], p["alpha"], p["C_th"], p["R_th"], p["T_amb"], 200.0
    )
    ode = _ode_schedule(segments, p, 200.0, 80)
    for closed, num in zip(ends, ode, strict=True):
        assert float(closed) - p["T_amb"] == pytest.approx(num - p["T_amb"], rel=1e-6)
    assert 0 < float(growth) < 1
    single, _ = wdg.schedule_temperatures(
        [(0.7, 60.0)], p["R20"], p["alpha"], p["C_th"], p["R_th"], p["T_amb"], 240.0
    )
    constant = wdg.duty_peak_temperature(
        0.7, p["R20"], p["alpha"], p["C_th"], p["R_th"], p["T_amb"], 60.0, 0.25
    )
    assert float(single[0]) == pytest.approx(float(constant), rel=1e-13)


def test_soft_iron_formulas_match_the_coil_model() -> None:
    """The criterion's soft-iron core (backend-neutral Nagaoka, fixed AGM steps) against
    cosim_models.magnetics.soft_iron_constants of the parameter set a design writes."""
    for d, length in ((13e-3, 20e-3), (5e-3, 25e-3), (15e-3, 8e-3), (30e-3, 5e-3)):
        assert wdg.nagaoka(d, length) == pytest.approx(mag.nagaoka_coefficient(d, length), rel=1e-11)
    values = dict(params.load("paper_coil", "coil").values)
    props = wdg.coil_properties(420, 0.25e-3, 0.281e-3, 13.8e-3, 17.2e-3)
    values |= {
        "turns": 420.0,
        "area": props["area"],
        "length": 17.2e-3,
        "diameter": props["outer_diameter"],
        "core_volume": props["core_volume"],
    }
    exact = mag.soft_iron_constants(values)
    m_sat, i_s = wdg.soft_iron_core(
        420.0,
        13.8e-3,
        props["outer_diameter"],
        17.2e-3,
        props["core_volume"],
        2.0,
        values["core_permeability"],
    )
    assert m_sat == pytest.approx(exact["core_saturation_moment"], rel=1e-12)
    assert i_s == pytest.approx(exact["core_soft_current_scale"], rel=1e-10)


def test_boost_hold_meets_a_duty_the_constant_current_cannot(tmp_path: Path) -> None:
    """A 4-minute hold under the soft-iron law within 40 g: no constant current closes the
    paper's offset with margin 0.2 below class B (the error names the fingertip mass and the
    winding temperature); a 3 A boost then a hold current does, below 130 degC over the hold."""
    const_text = SCHEDULE_SPEC
    for key in SCHEDULE_KEYS:
        const_text = const_text.replace(key, "")
    const = _write(tmp_path, "constant", const_text)
    coil = opt.coil_constants(const)
    assert coil.core_law == "soft_iron" and srch.search(const, coil, "mass").best is None
    with pytest.raises(CosimError) as info:
        opt.raise_infeasible(const, *srch.most_margin(const, coil))
    msg = str(info.value)
    assert "design infeasible" in msg and "fingertip mass" in msg and "winding temperature" in msg, msg
    sched = _write(tmp_path, "schedule", SCHEDULE_SPEC)
    best = srch.search(sched, opt.coil_constants(sched), "mass").best
    assert best is not None and best.hold_current is not None and best.boost_time is not None
    m = best.metrics
    assert m["feasible"] == 1 and m["margin"] >= 0.2 - 1e-6 and m["mass"] <= 0.040 + 1e-9
    assert m["hold_margin"] >= sched.constraints["hold_margin"] - 1e-6
    assert best.hold_current < 0.5 * best.current  # it holds on a fraction of the boost
    # the thermal constraint with the schedule: the ODE of the written coil stays below class B
    p = {**params.load("paper_coil", "coil").values, "R20": m["R20"], "C_th": m["C_th"], "R_th": m["R_th"]}
    tb = best.boost_time + 0.02  # the driver's ramp, counted at the boost current
    ends = _ode_schedule([(best.current, tb), (best.hold_current, 240.0 - tb)], p, 240.0, 1)
    assert max(ends) <= 403.15 * (1 + 1e-6)


def test_schedule_scene_drives_the_coil_through_the_driver_fmu(tmp_path: Path) -> None:
    sched = _write(tmp_path, "schedule", SCHEDULE_SPEC)
    best = srch.search(sched, opt.coil_constants(sched), "mass").best
    assert best is not None
    raw = ver.scene_dict(sched, best, "x")
    coil = raw["parts"]["coil"]
    assert coil["drive"] == "connected" and coil["core_law"] == "soft_iron" and "voltage" not in coil
    assert raw["parts"]["driver"]["parameters"]["current_hold"]["value"] == pytest.approx(best.hold_current)
    assert {"from": "driver.voltage", "to": "coil.voltage"} in raw["connections"]


@pytest.mark.parametrize(
    ("remove", "add", "key"),
    [
        (SCHEDULE_KEYS[2], "", "variables.boost_time"),
        (SCHEDULE_KEYS[0], "", "variables.hold_current"),
        (SCHEDULE_KEYS[2], 'boost_time = { min = 0.3, max = 600, unit = "s" }\n', "variables.boost_time.max"),
        ('core_law = "soft_iron"\n', 'core_law = "iron"\n', "design.core_law"),
    ],
)
def test_bad_schedule_spec_is_one_line(tmp_path: Path, remove: str, add: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(SCHEDULE_SPEC.replace(remove, add))
    with pytest.raises(InputError) as info:
        spec_mod.load(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and key in msg, msg


def test_mass_range_is_refused_for_a_fixed_target(tmp_path: Path) -> None:
    """The guidance target is fixed: an object-mass range names the key and says why."""
    text = GUIDANCE.read_text().replace(
        "samples = 2", 'samples = 2\nmasses = { value = [20, 40], unit = "g" }'
    )
    path = tmp_path / "mass.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        spec_mod.load(path)
    msg = str(info.value)
    assert "\n" not in msg and "region.masses" in msg and "guidance" in msg, msg


def test_nagaoka_terminates_where_the_agm_stalls() -> None:
    """models/magnetics.py's AGM loop looped for ever when a and b ended one ulp apart (found
    designing a 14.5 x 14.4 mm core); capped, it gives Nagaoka's coefficient there."""
    k = mag.nagaoka_coefficient(14.5e-3, 14.4e-3)
    assert k == pytest.approx(float(wdg.nagaoka(14.5e-3, 14.4e-3)), rel=1e-12)
    assert math.isfinite(k) and 0 < k < 1


LIFT = ROOT / "designs" / "plate_lift.toml"


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        (
            'masses = { value = [4, 8], unit = "g" }',
            'offsets = { value = [[0, 0, 60]], unit = "mm" }',
            "region.offsets",
        ),
        (
            'masses = { value = [4, 8], unit = "g" }',
            'masses = { value = [4, -8], unit = "g" }',
            "region.masses",
        ),
        (
            'masses = { value = [4, 8], unit = "g" }',
            'masses = { value = [4, 8], unit = "s" }',
            "region.masses.unit",
        ),
    ],
)
def test_bad_lift_region_is_one_line(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = LIFT.read_text()
    assert old in text
    path = tmp_path / "lift.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(InputError) as info:
        spec_mod.load(path)
    msg = str(info.value)
    assert "\n" not in msg and key in msg, msg


def test_lift_criterion_is_the_plate_parts_threshold() -> None:
    """The design's lift pull (U-core law of the noncontact scene) against the closed form the
    plate part uses for its lift threshold, at the scene's own coil: μ0 N² i² A_g/(4 (g + g_min)²)."""
    sp = spec_mod.load(LIFT)
    assert sp.kind == "lift" and sp.plate == "plate" and sp.masses == pytest.approx((0.004, 0.008))
    from cosim.design import criterion as crit

    lift = crit.lift_setup(sp.scene, sp.coil, sp.plate)
    assert (lift.law, lift.gap, lift.gap_area, lift.min_gap) == ("ucore", 0.06, 1e-4, 5e-4)
    i, n = 0.41, 1200.0
    pull = crit.lift_pull(lift, i, n, 0.0, 0.0, 0.0)
    assert pull == pytest.approx(mag.MU0 * n**2 * i**2 * 1e-4 / (4 * 0.0605**2), rel=1e-12)


def test_predict_margin_is_a_safety_margin_on_the_prediction() -> None:
    """verify.predict_margin moves the prediction's threshold (docs/design.md, "Agreement of the
    criterion with co-simulation"): a point at margin 0.014 that stalls agrees at 0.35, not at 0."""
    import xarray as xr

    from cosim.design.run import Check

    study = xr.Dataset(
        {
            "contact_time": ("case", [0.1, np.nan, np.nan]),
            "min_temperature_margin": ("case", [100.0, 100.0, 100.0]),
            "final_gap": ("case", [-1e-4, 0.01, 0.02]),
        }
    )
    pts = ver.Points(np.zeros((3, 3)) + 0.02, np.full(3, 1e4))
    predicted = np.array([0.9, 0.014, -0.1])
    before = Check("paper", None, pts, predicted, study, 0.6, False, 0.0)
    after = Check("paper", None, pts, predicted, study, 0.6, False, 0.35)
    assert before.agreement == pytest.approx(2 / 3) and len(before.disagreements()) == 1
    assert after.agreement == 1.0 and after.disagreements() == []


def test_driver_fmu_follows_the_boost_hold_schedule(tmp_path: Path) -> None:
    """The driver FMU (the project's FMI 2.0 CS exporter, its clock a state) in FMPy: voltage =
    clamp(i_ref(t) R, -V_max, V_max) at every output point, the boost clamped at the supply, the
    ramp linear, the hold i_h R; written again only when its content changes."""
    import fmpy

    path = driver.build(tmp_path)
    stamp = path.stat().st_mtime_ns
    assert driver.build(tmp_path).stat().st_mtime_ns == stamp  # the same FMU: not copied again
    ib, ih, tb, tr, vmax, r = 1.0, 0.25, 0.1, 0.02, 12.0, 20.0  # [A, A, s, s, V, Ohm]
    start = {"current_boost": ib, "current_hold": ih, "boost_time": tb, "ramp_time": tr, "voltage_max": vmax}
    res = fmpy.simulate_fmu(
        str(path),
        stop_time=0.2,
        step_size=1e-3,
        output_interval=1e-3,
        start_values={**start, "resistance": r},
        output=["voltage", "clock"],
    )
    t = res["time"]
    np.testing.assert_allclose(res["clock"], t, rtol=0, atol=1e-12)  # the clock state is the time
    s = t - tb
    eps = driver.EDGE * max(tb, 1.0)
    i_ref = np.where(s + eps < 0, ib, np.where(s + eps < tr, ib + (ih - ib) * s / tr, ih))
    np.testing.assert_allclose(res["voltage"], np.clip(i_ref * r, -vmax, vmax), rtol=0, atol=1e-9)
    assert res["voltage"][0] == vmax and res["voltage"][-1] == pytest.approx(ih * r, abs=1e-12)
