"""What a unit must be able to do for the master's settings: roll back, change its step.

A co-simulation FMU without ``canGetAndSetFMUstate`` cannot restore an earlier state (so the
start-up of extrapolation does not iterate with it: :class:`cosim.master.master.Master`), and an
FMI 2.0 one without ``canHandleVariableCommunicationStepSize`` cannot change its step; such
units say so through ``can_rollback`` / ``variable_step`` (:mod:`cosim.units.fmu_base`,
:mod:`cosim.units.fmu_cs`), and :func:`check` refuses them, when the master is set up, for
the settings that need it (docs/fmu-parts.md, "How each interface runs").
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from cosim.errors import CosimError

if TYPE_CHECKING:
    from cosim.master.settings import MasterSettings
    from cosim.units import Unit


def check(units: list[Unit], settings: MasterSettings) -> None:
    """Refuse units that cannot roll back (``can_rollback`` false) with an algorithm that restores
    states (iterated or Newton coupling, adaptive steps), and units with a fixed communication step (``variable_step`` false) with adaptive steps."""
    # "auto" falls back to explicit Gauss-Seidel for co-simulation units; monolithic restores nothing
    iterated = settings.coupling not in ("explicit", "auto", "monolithic")
    restores = iterated or settings.adaptive  # extrapolation: its start-up steps at a lower order
    for u in units:
        if restores and not getattr(u, "can_rollback", True):
            raise CosimError(
                f"unit '{u.name}' cannot roll back (its FMU does not declare canGetAndSetFMUstate), "
                f"which the {settings.algorithm} algorithm with these settings needs: use jacobi or "
                "gauss-seidel with a fixed step"
            )
        if settings.adaptive and not getattr(u, "variable_step", True):
            raise CosimError(
                f"unit '{u.name}' cannot change its communication step (its FMU does not declare "
                "canHandleVariableCommunicationStepSize): adaptive = true is not possible"
            )


__all__ = ["check"]
