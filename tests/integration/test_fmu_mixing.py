"""Mixing: a Reference FMU drives the project's coil, which pulls the project's finger.

The scene couples the Reference VanDerPol FMU (FMI 2.0, model exchange, a ``type = "fmu"`` part
started at x0 = 0, x1 = 100) with the coil and finger FMUs and the magnetic block: VanDerPol's
``x0`` (a ramp from 0 to about 2 in 20 ms, given the unit V by the part's ``units`` table) is the
coil voltage (``drive = "connected"``).  The master's Jacobi run is checked against the same
coupling written by hand here: the units of the same assembly stepped in a plain loop with the
zero-order hold, the magnetic block evaluated from the outputs at each communication point (the
adapters themselves are checked by tests/integration/test_reference_fmus.py).  Both compute the
same operations on the same FMUs, so they agree to 1e-12 (relative to each port's peak).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import cosim
from cosim import cli
from cosim.assembly.builder import assemble
from cosim.config import scene as scene_mod

DATA = Path(__file__).resolve().parents[1] / "data" / "reference-fmus"
STEP, STOP = 5e-4, 0.02

SCENE = """
[scene]
name = "vdp_coil"
description = "The Reference VanDerPol FMU's x0 [V] drives a fingertip coil near a magnet"
stop_time = {{ value = {stop}, unit = "s" }}

[master]
algorithm = "jacobi"
step = {{ value = {step}, unit = "s" }}

[parts.finger]
type = "finger"
parameters = "pneuflex"
pressure = {{ value = 10, unit = "kPa" }}
base = {{ value = [0, 0, 0], unit = "mm" }}
base_yaw = {{ value = 180, unit = "deg" }}
initial = "straight"

[parts.coil]
type = "coil"
parameters = "paper_coil"
mount = "finger"
drive = "connected"

[parts.vdp]
type = "fmu"
path = "{fmu}"
interface = "model-exchange"
parameters = {{ x0 = 0.0, x1 = 100.0 }}   # x0 ramps from 0 V to about 2 V in 20 ms
units = {{ x0 = "V" }}

[parts.target]
type = "permanent_magnet"
parameters = "n52_d10h5"
offset_from = "coil"
offset = {{ value = [25, 10, 4], unit = "mm" }}

[parts.magnetics]
type = "magnetics"
law = "dipole"
elements = ["coil", "target"]
contact_stiffness = {{ value = 2e4, unit = "N/m" }}
contact_damping = {{ value = 20, unit = "N.s/m" }}

{connections}
"""
CONNECTIONS = [
    ("vdp.x0", "coil.voltage"),
    ("finger.tip_position", "magnetics.coil_position"),
    ("finger.tip_axis", "magnetics.coil_axis"),
    ("finger.tip_velocity", "magnetics.coil_velocity"),
    ("coil.moment", "magnetics.coil_moment"),
    ("coil.current", "magnetics.coil_current"),
    ("target.position", "magnetics.target_position"),
    ("target.axis", "magnetics.target_axis"),
    ("target.velocity", "magnetics.target_velocity"),
    ("target.moment", "magnetics.target_moment"),
    ("magnetics.coil_force", "finger.force"),
    ("magnetics.coil_torque", "finger.torque"),
]


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mixing")
    conns = "\n".join(f'[[connections]]\nfrom = "{a}"\nto = "{b}"' for a, b in CONNECTIONS)
    fmu = os.path.relpath(DATA / "fmi2" / "VanDerPol.fmu", tmp)
    path = tmp / "vdp_coil.toml"
    path.write_text(SCENE.format(stop=STOP, step=STEP, fmu=fmu, connections=conns))
    return path


class ByHand:
    """The Jacobi coupling written out, on the units of the scene's own assembly."""

    def __init__(self, scene_path: Path) -> None:
        asm = assemble(scene_mod.load(scene_path))
        self.units = {u.name: u for u in asm.units}
        self.y: dict[str, dict[str, np.ndarray]] = {}
        self.u: dict[str, dict[str, np.ndarray]] = {n: {} for n in self.units}
        for (unit, port), value in asm.fixed_inputs.items():
            self.u[unit][port] = np.asarray(value, dtype=float)

    def read(self, name: str) -> None:
        out = self.units[name].outputs()
        self.y[name] = {p.name: out[p.slice] for p in self.units[name].outputs_.values()}

    def set_inputs(self, name: str, gather: bool = True) -> None:
        for a, b in CONNECTIONS:  # gather the connected inputs from the current outputs
            (su, sp), (du, dp) = a.split("."), b.split(".")
            if du == name and gather:
                self.u[du][dp] = self.y[su][sp].copy()
        ports = self.units[name].inputs.values()
        parts = [self.u[name].get(p.name, np.zeros(p.size)) for p in ports]
        self.units[name].set_inputs(np.concatenate(parts) if parts else np.zeros(0))

    def magnetics(self) -> None:
        self.set_inputs("magnetics")
        self.read("magnetics")

    def run(self) -> dict[str, np.ndarray]:
        """Outputs of every unit at each communication point, as ``unit__port`` arrays."""
        for name in self.units:  # as the master starts: state outputs first, then the network, twice
            self.units[name].initialize(0.0)
        for name in ("vdp", "coil", "finger", "target"):  # inputs as set up (fixed, else zero)
            self.set_inputs(name, gather=False)
            self.read(name)
        for _ in range(2):
            self.magnetics()
            for name in ("coil", "finger"):
                self.set_inputs(name)
                self.read(name)
        rows = [self.snapshot()]
        for k in range(int(round(STOP / STEP))):
            for name in ("vdp", "coil", "finger"):  # Jacobi: every unit sees the outputs at t
                self.set_inputs(name)
            for name in ("vdp", "coil", "finger"):
                self.units[name].step(k * STEP, STEP)
                self.read(name)
            self.magnetics()
            rows.append(self.snapshot())
        for u in self.units.values():
            u.close()
        first = rows[0]
        return {f"{n}__{p}": np.array([r[n][p] for r in rows]).squeeze() for n in first for p in first[n]}

    def snapshot(self) -> dict[str, dict[str, np.ndarray]]:
        return {n: {p: v.copy() for p, v in d.items()} for n, d in self.y.items()}


def test_a_reference_fmu_drives_the_coil_as_the_hand_written_coupling_does(scene_path):
    ds = cosim.run(scene_path, extrapolation=0)  # the hand-written coupling holds the inputs
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    hand = ByHand(scene_path).run()
    assert abs(np.ptp(hand["vdp__x0"])) > 0.0 and np.max(np.abs(hand["coil__current"])) > 1e-3
    for key in ("vdp__x0", "coil__current", "coil__moment", "finger__tip_position", "magnetics__coil_force"):
        ours, theirs = ds[key].values, hand[key]
        assert ours.shape == theirs.shape, key
        scale = max(float(np.max(np.abs(theirs))), 1e-300)
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * scale, key


def test_a_dimensionless_output_cannot_drive_the_coil_without_a_unit(scene_path, tmp_path):
    text = scene_path.read_text().replace('units = { x0 = "V" }\n', "")
    text = text.replace('path = "', f'path = "{os.path.relpath(scene_path.parent, tmp_path)}/', 1)
    bad = tmp_path / "no_unit.toml"
    bad.write_text(text)
    with pytest.raises(cosim.InputError, match=r"unit mismatch: vdp.x0 is \[1\], coil.voltage expects \[V\]"):
        cosim.run(bad)


EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gap_controller"


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    """The example scene next to its FMU, built from the C source by the example's build script."""
    tmp = tmp_path_factory.mktemp("example")
    done = subprocess.run(
        [sys.executable, str(EXAMPLE / "build.py"), "--out", str(tmp)], capture_output=True, text=True
    )
    if done.returncode != 0 and "not found" in done.stderr:
        pytest.skip(f"no C compiler: {done.stderr.strip()}")
    assert done.returncode == 0, done.stderr
    shutil.copy(EXAMPLE / "gap_controller.toml", tmp / "gap_controller.toml")
    return tmp


def test_the_example_controller_fmu_drives_the_coil_through_cosim_run(example):
    out = example / "run.h5"
    code = cli.main(["run", str(example / "gap_controller.toml"), "--stop-time", "0.04", "--out", str(out)])
    assert code == 0
    ds = xr.load_dataset(out)
    gap, volts = ds["magnetics__gap_coil_target"].values, ds["controller__voltage"].values
    # the controller's law at every communication point, from the gap it was given
    np.testing.assert_allclose(volts, np.clip(4.0 + 600.0 * gap, 0.0, 12.0), rtol=1e-12, atol=0)
    assert volts[0] == 12.0 and volts[-1] < 12.0  # saturated at the start, then the gap closes


def test_a_bad_fmu_part_is_one_line_through_the_cli(example, capsys):
    text = (example / "gap_controller.toml").read_text()
    bad = example / "bad.toml"
    bad.write_text(text.replace("parameters.gain =", "parameters.gian ="))
    assert cli.main(["run", str(bad)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "parts.controller.parameters.gian" in lines[0], lines
