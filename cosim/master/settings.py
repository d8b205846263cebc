"""Co-simulation settings and the connection/monitor records of the master (docs/numerics.md)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from cosim.core.algorithms import ERROR_ESTIMATES
from cosim.errors import CosimError

ALGORITHMS = (
    "auto",
    "monolithic",
    "jacobi",
    "gauss-seidel",
    "jacobi-iterated",
    "gauss-seidel-iterated",
    "newton",
)
"""``auto``: ``monolithic`` when no unit needs co-simulation, else ``gauss-seidel``
(:func:`cosim.master.monolithic.resolve`); ``monolithic``: one CVODE system, no macro step;
the others: co-simulation algorithms (docs/numerics.md)."""
DEFAULT_EXTRAPOLATION = 2
"""The extrapolation order of an explicit co-simulation (``jacobi``, ``gauss-seidel``, fixed or
adaptive step) that does not set one (``extrapolation`` left out): measured the most accurate of
0, 1, 2 on the bundled scenes, and as fast or faster at a fixed step (docs/numerics.md, "The
default extrapolation").  The master uses 0 when nothing is coupled (no stateful unit has a
connected input), for the iterated couplings (with order 2 Newton is unstable on the stress
suite's stiff oscillator, where with 0 it stays bounded) and for the monolithic algorithm."""
LIMIT_POLICIES = ("flag", "stop", "cut")
TOLERANCE_CONTROLS = ("local", "global")


@dataclass(frozen=True)
class Connection:
    """``src_unit.src_port -> dst_unit.dst_port`` (ports of equal size and unit)."""

    src_unit: str
    src_port: str
    dst_unit: str
    dst_port: str


@dataclass(frozen=True)
class LimitMonitor:
    """Watch ``unit.output`` (a margin: negative means violated) after every step.

    ``policy``: ``flag`` (record only), ``stop`` (end the run, status
    ``stopped``) or ``cut`` (set the fixed input ``cut_input`` of ``unit`` to 0
    from then on: the driver is switched off).
    """

    unit: str
    output: str
    policy: str
    cut_input: str = ""


@dataclass
class MasterSettings:
    algorithm: str = "gauss-seidel"
    step: float = 5e-4  # macro step [s] (adaptive: the largest step and the output grid)
    start_time: float = 0.0  # [s]
    stop_time: float = 1.0  # [s]
    order: tuple[str, ...] = ()
    blowup: float = 1e8  # largest |value| of any output or state accepted
    record_every: int = 1  # record every n-th macro step (fixed step)
    extrapolation: int | None = None  # order of the input polynomials: 0 (hold), 1, 2; None: the default
    coupling_tolerance: float = 1e-6  # iterated coupling: normalised residual accepted
    max_iterations: int = 20  # iterated coupling: sweeps per step at most
    adaptive: bool = False
    tolerance: float = 1e-4  # adaptive: normalised error estimate accepted per step
    step_min: float = 0.0  # adaptive: smallest step [s]; 0 means step / 1024
    step_max: float = 0.0  # adaptive: largest step [s], rounded down to step / 2^c; 0 means step
    error_estimate: str = "doubling"  # adaptive: "doubling" or "predictor"
    tolerance_control: str = "local"  # adaptive: "local" (per step) or "global" (whole run, passes)
    max_passes: int = 6  # global tolerance control: runs at decreasing tolerances at most
    cvode_history: bool = True  # with extrapolation >= 1: CVODE continues across macro steps
    accuracy: float = 1e-2  # fixed step: estimated coupling error accepted (cosim.master.error_estimate)
    error_samples: int = 32  # fixed step: sampled step pairs of the coupling error estimate (0: none)

    @property
    def sweep(self) -> str:
        if self.algorithm in ("auto", "monolithic"):
            return self.algorithm
        return "jacobi" if self.algorithm in ("jacobi", "jacobi-iterated", "newton") else "gauss-seidel"

    @property
    def coupling(self) -> str:
        if self.algorithm in ("auto", "monolithic"):
            return self.algorithm
        if self.algorithm == "newton":
            return "newton"
        return "fixed-point" if self.algorithm.endswith("-iterated") else "explicit"

    def check(self) -> None:
        """One-line errors for settings that cannot work."""
        if self.algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm '{self.algorithm}' (expected {', '.join(ALGORITHMS)})")
        if self.extrapolation not in (None, 0, 1, 2):
            raise CosimError(f"extrapolation order must be 0, 1 or 2, got {self.extrapolation}")
        if self.error_estimate not in ERROR_ESTIMATES:
            raise CosimError(
                f"unknown error estimate '{self.error_estimate}' (expected {', '.join(ERROR_ESTIMATES)})"
            )
        for name in ("step", "coupling_tolerance", "tolerance"):
            if not getattr(self, name) > 0:
                raise CosimError(f"master setting {name} must be positive, got {getattr(self, name)}")
        if self.tolerance_control not in TOLERANCE_CONTROLS:
            raise CosimError(
                f"unknown tolerance_control '{self.tolerance_control}' (expected {', '.join(TOLERANCE_CONTROLS)})"
            )
        self._check_adaptive()
        if self.max_passes < 2:
            raise CosimError(f"max_passes must be at least 2, got {self.max_passes}")
        if self.max_iterations < 1:
            raise CosimError(f"max_iterations must be at least 1, got {self.max_iterations}")
        if self.step_min < 0 or self.step_min > self.step:
            raise CosimError(f"step_min must be in [0, step = {self.step:g} s], got {self.step_min:g} s")
        if self.step_max < 0 or self.step_max > self.step or (0 < self.step_max < 2 * self.min_step()):
            raise CosimError(
                f"step_max must be 0 (the step) or in [2 step_min = {2 * self.min_step():g} s, "
                f"step = {self.step:g} s], got {self.step_max:g} s"
            )

    def _check_adaptive(self) -> None:
        if self.algorithm == "monolithic" and self.adaptive:
            raise CosimError(
                "adaptive = true needs a co-simulation algorithm: the monolithic algorithm has no macro step "
                "(its integrator chooses its own steps)"
            )
        if self.tolerance_control == "global" and not self.adaptive:
            raise CosimError(
                "tolerance_control = 'global' needs adaptive = true (it controls the adaptive step)"
            )

    def describe(self) -> dict[str, Any]:
        """The settings as dataset attributes."""
        return {
            "algorithm": self.algorithm,
            "sweep": self.sweep,
            "coupling": self.coupling,
            "extrapolation": self.extrapolation,
            "coupling_tolerance": self.coupling_tolerance,
            "max_iterations": self.max_iterations,
            "adaptive": int(self.adaptive),
            "tolerance": self.tolerance if self.adaptive else 0.0,
            "step_min": self.min_step() if self.adaptive else self.step,
            "step_max": (self.step_max or self.step) if self.adaptive else self.step,
            "error_estimate": self.error_estimate if self.adaptive else "predictor",
            "tolerance_control": self.tolerance_control if self.adaptive else "",
        }

    def resolved(self, coupling: str, coupled: bool) -> MasterSettings:
        """These settings with the default extrapolation filled in (a copy; unchanged when it is set):
        :data:`DEFAULT_EXTRAPOLATION` for the ``explicit`` coupling (``coupling``: :attr:`coupling`
        with ``auto`` resolved) of ``coupled`` units, else 0."""
        if self.extrapolation is not None:
            return self
        order = DEFAULT_EXTRAPOLATION if coupled and coupling == "explicit" else 0
        return dataclasses.replace(self, extrapolation=order)

    def min_step(self) -> float:
        return self.step_min if self.step_min > 0 else self.step / 1024.0


SCENE_KEYS = (
    "extrapolation",
    "coupling_tolerance",
    "max_iterations",
    "adaptive",
    "tolerance",
    "step_min",
    "step_max",
    "error_estimate",
    "tolerance_control",
    "max_passes",
    "cvode_history",
    "accuracy",
    "error_samples",
)
"""``[master]`` keys of a scene that map one to one onto :class:`MasterSettings` fields."""


def apply_scene_settings(settings: MasterSettings, master: dict[str, Any] | None) -> MasterSettings:
    """Copy the algorithm settings of a scene's validated ``[master]`` table into ``settings``."""
    for key in SCENE_KEYS if master else ():
        assert master is not None
        value = master.get(key)
        if value is not None:
            kind = int if key == "extrapolation" else type(getattr(settings, key))  # None: the default
            setattr(settings, key, kind(value))
    return settings


__all__ = [
    "ALGORITHMS",
    "DEFAULT_EXTRAPOLATION",
    "LIMIT_POLICIES",
    "SCENE_KEYS",
    "TOLERANCE_CONTROLS",
    "Connection",
    "LimitMonitor",
    "MasterSettings",
    "apply_scene_settings",
]
