"""The fastest coupled time scale of a scene, checked against its macro step at load (docs/reliability.md).

An explicit or iterated co-simulation exchanges values only at macro steps, so a
dynamics that lives *between* two units (a loop through the connections) must be
slower than the step: a contact spring between a magnet element and a moving
body oscillates with ``ω = sqrt(k / m)``; coupled at the step ``h`` it is
unstable beyond ``ω h = 2`` (refused at load) and inaccurate before (the run's
coupling error estimate, :mod:`cosim.master.error_estimate`, says how much).  The time scales read from the scene and its parameter sets:

* **contact** of every ``magnetics`` part: ``τ = sqrt(m / k)`` with the contact
  stiffness ``k`` and the moving mass ``m`` of its lightest movable element (a
  coil mounted on a finger: the coil's ``mass``; a magnet mounted on a plate: the
  plate's ``mass``; two movable elements: their reduced mass), and ``τ = m / c``
  with its contact damping ``c``.  Fixed elements do not move;
* **coil circuit** ``τ = L / R20`` of a coil whose inputs are connected to other
  units (a loop through the coupling; a coil driven only by its own voltage is
  integrated inside its FMU and its transient is no coupled time scale).

* **finger modes** of a finger whose inputs are connected to other units: the
  eigenvalues ``λ`` of its linearised dynamics at its initial state
  (:func:`cosim.parts.finger.modes`); the fastest *oscillatory* mode (a complex
  pair) gives ``τ = 1 / |λ|``.  The real (overdamped) modes are not coupled time
  scales: they are integrated inside the finger FMU (CVODE, BDF, stiff), and a
  decaying mode driven by an input held over the step is stable at any step (the
  bundled fingers' fastest decays are 3.4 µs, their fastest oscillation 10 ms).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.parts import finger as finger_part


@dataclass(frozen=True)
class TimeScale:
    """One coupled time scale ``seconds`` [s] and what it is (names the part and the values)."""

    seconds: float
    what: str


def _moving_mass(
    name: str, parts: Mapping[str, dict[str, Any]], values: Mapping[str, Mapping[str, float]]
) -> float:
    """The mass [kg] that moves with element ``name`` (inf when it is fixed)."""
    part = parts[name]
    mount = part.get("mount") or ""
    if not mount:
        return math.inf
    if parts.get(mount, {}).get("type") == "plate" and "mass" in values.get(mount, {}):
        return float(values[mount]["mass"])
    return float(values.get(name, {}).get("mass", math.inf))


def coupled(
    parts: Mapping[str, dict[str, Any]],
    connections: list[tuple[str, str, str, str]],
    values: Mapping[str, Mapping[str, float]],
    blocks: Mapping[str, Any] | None = None,
) -> list[TimeScale]:
    """The coupled time scales of a scene: ``parts`` (validated), its connections, the SI parameter
    ``values`` of every part with a parameter set (name -> key -> value) and the assembly's scene
    ``blocks`` (name -> :class:`~cosim_models.block.Block` with its initial state; the finger modes)."""
    scales: list[TimeScale] = []
    for name, part in parts.items():
        if part["type"] != "magnetics":
            continue
        k = float(part["contact_stiffness"])
        masses = sorted(_moving_mass(e, parts, values) for e in part["elements"])
        masses = [m for m in masses if math.isfinite(m) and m > 0]
        if not masses or not k > 0:
            continue
        m = masses[0] * masses[1] / (masses[0] + masses[1]) if len(masses) > 1 else masses[0]
        scales.append(
            TimeScale(
                math.sqrt(m / k),
                f"contact of parts.{name}: sqrt(m/k) with m = {m * 1e3:.3g} g, k = {k:.3g} N/m",
            )
        )
        c = float(part.get("contact_damping") or 0.0)
        if c > 0:  # a damper coupled at the step h is unstable beyond h c / m = 2, as a spring at omega h = 2
            scales.append(
                TimeScale(
                    m / c, f"contact damping of parts.{name}: m/c with m = {m * 1e3:.3g} g, c = {c:.3g} N.s/m"
                )
            )
    fed = {dst for (_, _, dst, _) in connections}
    for name, part in parts.items():
        v = values.get(name, {})
        if part["type"] == "coil" and name in fed and "L" in v and v.get("R20", 0) > 0:
            tau = float(v["L"]) / float(v["R20"])
            scales.append(TimeScale(tau, f"circuit of coil parts.{name}: L/R20 = {tau * 1e3:.3g} ms"))
        if part["type"] == "finger" and name in fed and blocks is not None and name in blocks:
            scales += _finger_modes(name, part, blocks[name])
    return sorted(scales, key=lambda s: s.seconds)


OSCILLATORY = 1e-9
"""A mode is oscillatory when ``|Im λ| > OSCILLATORY |λ|`` (a real mode's finite-difference imaginary part is 0)."""


def _finger_modes(name: str, part: Mapping[str, Any], block: Any) -> list[TimeScale]:
    """The fastest oscillatory mode of finger ``name`` (none when all its modes are real)."""
    lam = finger_part.modes(block, float(part["pressure"]))
    osc = lam[np.abs(lam.imag) > OSCILLATORY * np.abs(lam)]
    if osc.size == 0:
        return []
    fast = osc[np.argmax(np.abs(osc))]
    size = abs(fast)
    return [
        TimeScale(
            1.0 / size,
            f"fastest oscillatory mode of finger parts.{name}: 1/|lambda| with lambda = "
            f"{fast.real:.3g} +- {abs(fast.imag):.3g}j 1/s ({abs(fast.imag) / (2 * math.pi):.3g} Hz, "
            f"damping ratio {-fast.real / size:.2f}) at its initial state",
        )
    ]


STABILITY = 2.0
"""Largest ``h / τ`` accepted: a spring coupled explicitly at the macro step ``h`` is unstable beyond
``ω h = 2`` (and inaccurate well before: the run's coupling error estimate says by how much)."""


def check_step(step: float, scales: list[TimeScale]) -> str:
    """Empty when the macro step ``step`` [s] is within :data:`STABILITY` times the fastest coupled time
    scale, else the reason (one line)."""
    if not scales or step <= STABILITY * scales[0].seconds:
        return ""
    fastest = scales[0]
    return (
        f"the macro step {step:.3g} s is longer than {STABILITY:g} x the fastest coupled time scale "
        f"{fastest.seconds:.3g} s ({fastest.what}; unstable beyond omega h = {STABILITY:g}): "
        f"use master.step <= {STABILITY * fastest.seconds:.2g} s"
    )
