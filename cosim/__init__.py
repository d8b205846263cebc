"""cosim: FMI-based co-simulation of soft robotic hands with magnets and electromagnets.

The front door is :func:`run`::

    import cosim
    ds = cosim.run("guidance")           # bundled scene name or a path
    ds["contact_time"].item()

It loads and validates the scene, builds (or reuses) the FMUs it needs, runs
the co-simulation master and returns a self-describing :class:`xarray.Dataset`.
:func:`study` runs a batch study, :func:`optimal_schedule` solves a scene's current-scheduling
problem.  The package is layered (docs/architecture.md): ``core`` < ``units`` < ``master`` <
``parts`` < ``config`` < ``assembly`` < ``verification``, ``analysis``, ``study``,
``schedule`` < ``api``, ``cli``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from cosim.api import run  # noqa: E402
from cosim.api import schedule as optimal_schedule  # noqa: E402
from cosim.core.events import contact_time, first_crossing  # noqa: E402
from cosim.design.run import design  # noqa: E402
from cosim.errors import CosimError, InputError, SimulationError  # noqa: E402
from cosim.study.runner import study  # noqa: E402

__all__ = [
    "CosimError",
    "InputError",
    "SimulationError",
    "__version__",
    "contact_time",
    "design",
    "first_crossing",
    "optimal_schedule",
    "run",
    "study",
]
