"""cosim: FMI-based co-simulation of soft robotic hands with magnets and electromagnets.

The front door is :func:`run`::

    import cosim
    ds = cosim.run("guidance")           # bundled scene name or a path
    ds["contact_time"].item()

It loads and validates the scene, builds (or reuses) the FMUs it needs, runs
the co-simulation master and returns a self-describing :class:`xarray.Dataset`.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .api import run  # noqa: E402
from .study import study  # noqa: E402

__all__ = ["run", "study", "__version__"]
