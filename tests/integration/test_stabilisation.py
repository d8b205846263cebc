"""The multi-contact stabilisation scene (models/scenes/hand_stabilisation.toml): a ball held by
three fingertips of the hand, with and without the palm and ball magnets, and the bisection of
the largest force pulse the grasp survives (cosim.analysis.grasp).  Shortened runs: the pulse at
0.15 s, the end at 0.3 s."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from cosim_models import MU0, STANDARD_GRAVITY

import cosim
from cosim import cli

pytestmark = pytest.mark.slow

SHORT = {"scene.stop_time": "0.3 s", "parts.ball.pulse_start": "0.15 s"}
NO_MAGNETS = {"parts.palm_magnet.params.remanence": "0 T"}
MASS = 0.03  # [kg], models/parameters/foam_ball.toml
MOMENT = 1.0 / MU0 * math.pi * 0.005**2 * 0.005  # [A.m2] each N52 d10h5 of the paper (B_r = 1 T)


def test_without_magnets_the_fingertips_carry_the_weight() -> None:
    ds = cosim.run(
        "hand_stabilisation", overrides={**SHORT, **NO_MAGNETS, "parts.ball.pulse_amplitude": "0 N"}
    )
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    assert int(ds["survived"]) == 1
    weight = MASS * STANDARD_GRAVITY
    contact = ds["ball_contact__object_force"].values[-1]
    np.testing.assert_allclose(contact, [0.0, 0.0, weight], atol=0.02 * weight)  # at rest: statics
    assert float(ds["final_palm_force"]) == 0.0  # the ball hangs below the palm
    normals = ds["contact_normal_force"].values[-1]
    assert normals[0] == pytest.approx(normals[1], rel=1e-6)  # index and ring: mirror images
    tail = ds["ball__position"].values[ds.time.values >= 0.25]
    assert np.ptp(tail, axis=0).max() < 5e-4  # settled: it creeps by less than 0.5 mm in 50 ms


def test_with_magnets_the_palm_holds_the_ball() -> None:
    """The two N52 magnets, 20 mm apart when the ball touches the palm, pull harder than the
    ball weighs (coaxial dipoles: F = 3 mu0 m^2 / (2 pi d^4) = 0.37 N > 0.29 N): the ball rests
    on the palm and the palm carries the difference."""
    ds = cosim.run("hand_stabilisation", overrides={**SHORT, "parts.ball.pulse_amplitude": "0 N"})
    d = np.linalg.norm(ds["ball__magnet_position"].values[-1] - ds["palm_magnet__position"].values[-1])
    assert d == pytest.approx(0.020, abs=2e-4)
    pull = 3 * MU0 * MOMENT**2 / (2 * math.pi * d**4)
    assert float(ds["final_palm_force"]) == pytest.approx(pull - MASS * STANDARD_GRAVITY, rel=0.02)
    assert float(ds["final_normal_force"]) == 0.0  # the fingertips are not needed


def test_a_coarse_bisection_brackets_the_largest_pulse(capsys: pytest.CaptureFixture[str]) -> None:
    """``cosim grasp``: the bisection's bracket and every run, each consistent with the survival
    criterion (a lost run ends more than the 5 mm hold tolerance from the held pose)."""
    sets = [f"{k}={v}" for k, v in {**SHORT, **NO_MAGNETS}.items()]
    argv = ["grasp", "hand_stabilisation", "--resolution", "0.5", "--start", "1"]
    assert cli.main([*argv, *(a for kv in sets for a in ("--set", kv))]) == 0
    lines = capsys.readouterr().out.splitlines()
    head = re.match(r"grasp hand_stabilisation \(as set\): survives (\S+) N, lost at (\S+) N", lines[0])
    assert head is not None, lines[0]
    survived, lost = float(head[1]), float(head[2])
    assert 0 < lost - survived <= 0.5
    runs = [re.match(r"\s*(\S+) N  (held|lost)  final displacement (\S+) mm", line) for line in lines[1:]]
    assert runs and all(runs)
    held = [(float(m[1]), float(m[3])) for m in runs if m and m[2] == "held"]
    gone = [(float(m[1]), float(m[3])) for m in runs if m and m[2] == "lost"]
    assert max(a for a, _ in held) == survived and min(a for a, _ in gone) == lost  # monotonic survival
    assert all(disp >= 5.0 for _, disp in gone) and all(disp < 5.0 for _, disp in held)


def test_grasp_needs_a_held_object(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["grasp", "guidance"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim: error: ") and "report.held_object" in err and "\n" not in err


@pytest.mark.parametrize(
    ("setting", "expected"),
    [
        ("parts.hand.lines.thumb=", "parts.hand.lines.thumb: missing pressure of this line [Pa]"),
        ("parts.ball.palm=ball_magnet", "parts.ball.palm: expected a hand part"),
        (
            "parts.ball.magnet=palm_magnet",
            "parts.ball.magnet: expected a permanent_magnet part with mount = 'ball'",
        ),
    ],
)
def test_bad_hand_and_object_tables_are_one_line_errors(
    capsys: pytest.CaptureFixture[str], setting: str, expected: str
) -> None:
    assert cli.main(["run", "hand_stabilisation", "--set", setting]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim: error: ") and expected in err and "\n" not in err


def test_fingertip_coils_add_their_pull_to_the_contact_reaction() -> None:
    """hand_stabilisation_tips: the index and ring fingertips carry the paper's coils, which
    attract each other across the ball.  Each finger's force input is the sum the contact block
    forms: the magnetic force on its coil plus the ball's reaction, and the pull squeezes the
    ball (larger fingertip normal forces than with the coils off, their mass kept)."""
    short = {**SHORT, "parts.ball.pulse_amplitude": "0 N"}
    on = cosim.run("hand_stabilisation_tips", overrides=short)
    off = cosim.run(
        "hand_stabilisation_tips",
        overrides={**short, "parts.coil_index.voltage": "0 V", "parts.coil_ring.voltage": "0 V"},
    )
    assert on.attrs["status"] == off.attrs["status"] == "ok"
    magnetic = on["magnetics__coil_index_force"].values
    reaction = -on["ball_contact__object_force"].values  # all three fingertips together
    on_tips = on["ball_contact__contact1_force"].values + on["ball_contact__contact2_force"].values
    on_tips += on["ball_contact__contact3_force"].values
    ring = on["magnetics__coil_ring_force"].values
    np.testing.assert_allclose(on_tips, reaction + magnetic + ring, rtol=0, atol=1e-12)
    pull = float(np.linalg.norm(magnetic[-1]))
    assert pull > 0.05  # [N] the coils attract across the ball
    assert on["contact_normal_force"].values[-1, 0] > off["contact_normal_force"].values[-1, 0] + 0.01
