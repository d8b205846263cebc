"""cosim_models: the physics of the magnetic soft-hand co-simulation.

This package is the ``models/`` folder of the repository, installed under the
import name ``cosim_models`` (a bare ``models`` would collide with other
projects).  It holds

* one module per physical block, each a set of pure CasADi/numpy functions and a
  ``build_dae`` that turns them into a :class:`casadi.DaeBuilder` for FMU export:
  :mod:`.magnetics` (dipoles, permanent magnets, the coil moment law),
  :mod:`.coil` (coil circuit with current and winding temperature),
  :mod:`.finger` (lumped-parameter pneumatic finger chain),
  :mod:`.contact` (unilateral spring-damper contact);
* ``parameters/``: parameter sets, TOML, each value with unit and source;
* ``scenes/``: the paper's scenes as TOML data files.

Everything is SI internally; the unit of every quantity is in its name or
docstring.
"""

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent
PARAMETERS_DIR = MODELS_DIR / "parameters"
SCENES_DIR = MODELS_DIR / "scenes"

MU0 = 1.25663706212e-6
"""Vacuum permeability μ0 [H/m] (CODATA 2018)."""

STANDARD_GRAVITY = 9.80665
"""Standard gravity [m/s²]."""

T_REF = 293.15
"""Reference temperature of the resistance law, 20 °C [K]."""
