"""Shared fixtures: parameter values, blocks and their FMUs (built once per session).

FMU builds are cached by content hash in ``<repo>/fmus`` (see :mod:`cosim.assembly.build`),
so a session after the first only pays for loading them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from cosim_models import STANDARD_GRAVITY
from cosim_models import coil as coil_model
from cosim_models import finger as finger_model
from cosim_models.block import Block

from cosim.assembly import build
from cosim.config import params


@dataclass(frozen=True)
class BuiltBlock:
    """A block together with the path of its FMU."""

    block: Block
    path: Path

    @property
    def parameters(self) -> dict[str, float]:
        """The block's exact parameter values, by name (to pass to an FMU unit)."""
        return dict(zip(self.block.names("params"), self.block.p0, strict=True))


def finger_values(
    base: tuple[float, float, float] = (0.0, 0.0, 0.0),
    base_yaw: float = 0.0,
    gravity: tuple[float, float, float] = (0.0, 0.0, -STANDARD_GRAVITY),
    axis_local: tuple[float, float, float] = (0.0, 0.0, -1.0),
    tip_mass: float | None = None,
) -> dict[str, float]:
    """The finger block's values, as :func:`cosim.parts.finger.scene_values` assembles them.

    ``tip_mass`` defaults to the mass of the paper's coil (the coil mounted at the tip).
    """
    v = dict(params.load("pneuflex", "finger").values)
    v["tip_mass"] = params.load("paper_coil", "coil").values["mass"] if tip_mass is None else tip_mass
    for c, val in zip("xyz", base, strict=True):
        v[f"base_{c}"] = float(val)
    v["base_yaw"] = float(base_yaw)
    for c, val in zip("xyz", gravity, strict=True):
        v[f"gravity_{c}"] = float(val)
    axis = np.asarray(axis_local, dtype=float)
    axis = axis / np.linalg.norm(axis)
    for c, val in zip("xyz", axis, strict=True):
        v[f"axis_local_{c}"] = float(val)
    return v


@pytest.fixture(scope="session")
def coil_values() -> dict[str, float]:
    return dict(params.load("paper_coil", "coil").values)


@pytest.fixture(scope="session")
def finger_segments() -> int:
    return int(round(params.load("pneuflex", "finger").values["segments"]))


@pytest.fixture(scope="session")
def coil_thermal_fmu(coil_values: dict[str, float]) -> BuiltBlock:
    block = coil_model.block(coil_values, thermal=True)
    return BuiltBlock(block, build.build(block).path)


@pytest.fixture(scope="session")
def coil_isothermal_fmu(coil_values: dict[str, float]) -> BuiltBlock:
    block = coil_model.block(coil_values, thermal=False)
    return BuiltBlock(block, build.build(block).path)


@pytest.fixture(scope="session")
def finger_fmu(finger_segments: int) -> BuiltBlock:
    block = finger_model.block(finger_values(), finger_segments)
    return BuiltBlock(block, build.build(block).path)


@pytest.fixture(scope="session")
def make_finger_values():  # type: ignore[no-untyped-def]
    """:func:`finger_values` as a fixture, for tests that need other bases or gravity."""
    return finger_values
