"""Inverse design: the closed-form capture case, the winding and duty formulas against the coil's
own ODE, the criterion against the coaxial dipole law, and spec errors (docs/design.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from cosim_models import MU0
from cosim_models import coil as coil_model
from cosim_models import winding as wdg
from scipy.integrate import solve_ivp

from cosim.config import params
from cosim.design import criterion as crit
from cosim.design import optimise as opt
from cosim.design import spec as spec_mod
from cosim.errors import CosimError, InputError

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "designs" / "guidance_capture.toml"


@pytest.mark.parametrize(
    ("m1", "force", "distance"), [(1.1, 0.5, 0.03), (0.3125, 2.0, 0.015), (2.0, 0.05, 0.06)]
)
def test_smallest_moment_matches_the_coaxial_dipole_law(m1: float, force: float, distance: float) -> None:
    """IPOPT on the criterion's force expression finds m2 = 2π d⁴ F / (3 μ0 m1) to 1e-6."""
    found = opt.smallest_moment(m1, force, distance)
    exact = 2 * math.pi * distance**4 * force / (3 * MU0 * m1)
    assert found == pytest.approx(exact, rel=1e-6)
    assert crit.coaxial_capture_moment(m1, force, distance) == pytest.approx(exact, rel=1e-15)


def test_lambda_is_the_coaxial_pull_over_the_spring() -> None:
    """Isotropic compliance c, coaxial moments: λ(s) = c F(d - s) / s with F = 3 μ0 m1 m2/(2π r⁴)."""
    c, m1, m2, d, contact = 0.02, 1.1, 0.3, 0.03, 0.0125
    axis = [1.0, 0.0, 0.0]
    C = (c * np.eye(3)).tolist()
    fr = np.linspace(0.05, 1.0, 20)
    lam = np.array(crit.lambdas(axis, C, np.array([d, 0, 0]), axis, m1, m2, contact, fr))
    s = fr * (d - contact)
    exact = c * 3 * MU0 * m1 * m2 / (2 * math.pi * (d - s) ** 4) / s
    np.testing.assert_allclose(lam, exact, rtol=1e-12)


def _ode_peak(i: float, p: dict[str, float], hold: float, duty: float, periods: int) -> float:
    """Peak winding temperature [K] with the current held at ``i`` for ``hold`` of every
    ``hold/duty``, integrating the coil's own thermal equation (cosim_models.coil)."""

    def rhs(_t: float, T: np.ndarray, on: bool) -> list[float]:
        R = coil_model.resistance(T[0], p["R20"], p["alpha"])
        return [((R * i**2 if on else 0.0) - (T[0] - p["T_amb"]) / p["R_th"]) / p["C_th"]]

    T, peak = p["T_amb"], p["T_amb"]
    for _ in range(periods):
        T = solve_ivp(rhs, (0, hold), [T], args=(True,), rtol=1e-11, atol=1e-9).y[0, -1]
        peak = max(peak, T)
        if duty < 1:
            T = solve_ivp(rhs, (0, hold / duty - hold), [T], args=(False,), rtol=1e-11, atol=1e-9).y[0, -1]
    return float(peak)


@pytest.mark.parametrize(
    ("i", "hold", "duty", "periods"), [(0.41, 724.5, 1.0, 1), (0.7, 60.0, 0.25, 60), (0.5, 120.0, 0.5, 100)]
)
def test_duty_peak_temperature_matches_the_coil_ode(i: float, hold: float, duty: float, periods: int) -> None:
    p = dict(params.load("paper_coil", "coil").values)
    closed = wdg.duty_peak_temperature(i, p["R20"], p["alpha"], p["C_th"], p["R_th"], p["T_amb"], hold, duty)
    rise = closed - p["T_amb"]
    assert _ode_peak(i, p, hold, duty, periods) - p["T_amb"] == pytest.approx(rise, rel=1e-6)


def test_duty_peak_temperature_is_smooth_through_the_runaway_current() -> None:
    """At g = 1/R_th - i² R20 α = 0 the hold heats linearly: θ = P0 t / C (no 0/0)."""
    R20, alpha, C, Rth, Tamb, hold = 25.0, 3.93e-3, 21.0, 30.0, 293.15, 100.0
    i = math.sqrt(1 / (Rth * R20 * alpha))
    p0 = i**2 * R20 * (1 + alpha * (Tamb - 293.15))
    rise = float(wdg.duty_peak_temperature(i, R20, alpha, C, Rth, Tamb, hold, 1.0)) - Tamb
    assert rise == pytest.approx(p0 * hold / C, rel=1e-9)


def test_winding_formulas_reproduce_the_paper_coil_estimates() -> None:
    """The paper coil (1200 turns of 0.25 mm wire on a Ø13 x 20 mm core) against the independent
    estimates of models/parameters/paper_coil.toml: R20 25 Ω, L 50 mH, 52 g, C_th 21 J/K, R_th 30 K/W."""
    pc = params.load("paper_coil", "coil").values
    p = wdg.coil_properties(1200, 0.25e-3, 0.281e-3, 13e-3, 20e-3)
    for key, tol in (("R20", 0.06), ("L", 0.05), ("mass", 0.03), ("C_th", 0.05), ("R_th", 0.01)):
        assert p[key] == pytest.approx(pc[key], rel=tol), key
    assert p["area"] == pytest.approx(pc["area"], rel=3e-3)  # the paper rounds S to 133 mm2
    assert p["core_volume"] == pytest.approx(pc["core_volume"], rel=2e-3)
    # R20 by hand: copper length N π (d_c + 2 t_b + t_w), t_w = N d_o² / (f l_c)
    t_w = 1200 * 0.281e-3**2 / (0.8 * 20e-3)
    length = 1200 * math.pi * (13e-3 + 1e-3 + t_w)
    assert p["R20"] == pytest.approx(1.7241e-8 * length / (math.pi * 0.25e-3**2 / 4), rel=1e-12)


def _spec_text(**changes: str) -> str:
    text = SPEC.read_text()
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('grades = ["N42", "N52"]', 'grades = ["N99"]', "variables.grades"),
        ('insulation_class = "B"', 'insulation_class = "Q"', "constraints.insulation_class"),
        ("duty = 0.25", "duty = 0.25\ncolour = 1", "constraints.colour"),
        ('optimise = "mass"', 'optimise = "cost"', "objective.optimise"),
        ("turns = { min = 100, max = 3000 }", "turns = { min = 3000, max = 100 }", "variables.turns.max"),
        ('magnet = "target"', 'magnet = "mug"', "design.magnet"),
    ],
)
def test_bad_spec_is_one_line_naming_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(_spec_text(**{old: new}))
    with pytest.raises(InputError) as info:
        spec_mod.load(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and key in msg


def test_infeasible_region_names_the_binding_constraint(tmp_path: Path) -> None:
    """A target 60 mm away: no coil within 60 g, 12 V and class B closes it."""
    path = tmp_path / "far.toml"
    text = _spec_text(
        **{
            'offset_low = { value = [23, 8, 2], unit = "mm" }\noffset_high = { value = [27, 12, 6], unit = "mm" }\nsamples = 2': 'offsets = { value = [[55, 22, 9]], unit = "mm" }',
            'magnet_size = "catalogue"': 'magnet_size = "continuous"',
            'grades = ["N42", "N52"]': 'grades = ["N52"]',
        }
    )
    path.write_text(text)
    from cosim.design.run import _choose

    sp = spec_mod.load(path)
    with pytest.raises(CosimError) as info:
        _choose(sp, opt.coil_constants(sp))
    msg = str(info.value)
    assert "\n" not in msg and "design infeasible" in msg and "binding:" in msg
    first = msg.split("binding:")[1].split("(")[0].strip()  # the most binding limit comes first
    bounds = {f"variables.{n} {op}" for n in opt.NAMES for op in ("<= max", ">= min")}
    assert first in set(opt.CONSTRAINT_NAMES.values()) | bounds, msg


def test_cli_bad_spec_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cosim.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(_spec_text(**{"duty = 0.25": "duty = 0.25\nhold_time = 1"}))
    assert main(["design", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim: error:") and "\n" not in err and "constraints.hold_time" in err


def test_pareto_front_of_mass_and_margin_is_non_dominated(tmp_path: Path) -> None:
    """Heavier points of the front buy margin; its ends are the single-objective optima."""
    from cosim.design import search

    text = _spec_text(
        **{
            'offset_low = { value = [23, 8, 2], unit = "mm" }\noffset_high = { value = [27, 12, 6], unit = "mm" }\nsamples = 2': 'offsets = { value = [[25, 10, 4]], unit = "mm" }',
            'magnet_size = "catalogue"': 'magnet_size = "continuous"',
            'grades = ["N42", "N52"]': 'grades = ["N52"]',
            'optimise = "mass"': 'pareto = ["mass", "margin"]\npoints = 4',
        }
    )
    path = tmp_path / "pareto.toml"
    path.write_text(text)
    sp = spec_mod.load(path)
    coil = opt.coil_constants(sp)
    front, _ = search.pareto(sp, coil, ("mass", "margin"), 4)
    mass = np.array([c.metrics["mass"] for c in front])
    margin = np.array([c.metrics["margin"] for c in front])
    assert len(front) == 4 and all(c.metrics["feasible"] for c in front)
    assert np.all(np.diff(mass) > 0) and np.all(np.diff(margin) > 0)
    assert margin[0] == pytest.approx(sp.constraints["margin"], abs=5e-3)  # least mass: margin at its floor
    assert mass[-1] == pytest.approx(
        sp.constraints["fingertip_mass"], rel=1e-3
    )  # most margin: mass at its cap
