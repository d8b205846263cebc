"""The stress suite: stiff and extreme cases, each with its expected outcome written down.

``cosim accuracy --stress`` runs them all and prints one line per case; the
tests run each case (``tests/integration/test_stress.py``).  Every case ends
either stable within its stated tolerance or stopped with a clear diagnosis;
a NaN or inf in a time series of a result is a failure of the case (the
documented sentinel ``contact_time = NaN`` for "no contact" excepted).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

from cosim import api
from cosim.assembly import builder
from cosim.config import scene as scene_mod
from cosim.master import MasterSettings
from cosim.verification import linear


@dataclass
class Outcome:
    passed: bool
    observed: str
    values: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    expected: str
    run: Callable[[], Outcome]


def _finite(ds: xr.Dataset) -> bool:
    return all(
        bool(np.isfinite(v.values).all())
        for name, v in ds.data_vars.items()
        if "time" in v.dims and np.issubdtype(v.dtype, np.number)
    )


def _initial(overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Initial coil position and axis, and the coil-target contact distance, of the guidance scene."""
    a = builder.assemble(scene_mod.load("guidance", overrides))
    try:
        d_c = sum(a.parameter_sets[e].values["contact_radius"] for e in ("coil", "target"))
        return {"axis": np.asarray(a.initial["finger"]["tip_axis"]), "contact_distance": float(d_c)}
    finally:
        for u in a.units:
            u.close()


def _mm(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x * 1e3:.9g}" for x in v) + "] mm"


def _tip_excursion(ds: xr.Dataset) -> float:
    tip = ds["tip_position"].values
    return float(np.max(np.linalg.norm(tip - tip[0], axis=1)))


def fast_coil() -> Outcome:
    # L/R = 0.5 us, a thousand times shorter than the 0.5 ms macro step (R20 = 25 Ohm)
    ds = api.run("guidance", {"parts.coil.params.L": "12.5 uH"}, stop_time=0.05)
    i_end = float(ds["coil_current"][-1])
    r_end = float(ds["coil__resistance"][-1])
    rel = abs(i_end - 10.25 / r_end) / (10.25 / r_end)
    steps = int(ds.attrs["integrator_steps"]) / max(int(ds.attrs["macro_steps"]), 1)
    ok = ds.attrs["status"] == "ok" and _finite(ds) and rel < 1e-6 and steps < 60
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, |i - V/R| / (V/R) = {rel:.1e}, {steps:.1f} integrator steps per macro step",
        {"current_error": rel},
    )


def stiff_finger() -> Outcome:
    ds = api.run(
        "guidance",
        {"parts.finger.params.k_flex": "300 N.m/rad", "parts.finger.params.k_lat": "900 N.m/rad"},
        stop_time=0.05,
    )
    exc = _tip_excursion(ds)
    ok = ds.attrs["status"] == "ok" and _finite(ds) and exc < 1e-4
    return Outcome(
        ok, f"status {ds.attrs['status']}, tip excursion {exc * 1e3:.3g} mm", {"tip_excursion": exc}
    )


def contact_start() -> Outcome:
    ini = _initial()
    offset = ini["axis"] * ini["contact_distance"]
    ds = api.run("guidance", {"parts.target.offset": _mm(offset)}, stop_time=0.03)
    gap = ds["gap"].values
    fmax = float(np.max(np.linalg.norm(ds["magnetic_force"].values, axis=1)))
    ok = ds.attrs["status"] == "ok" and _finite(ds) and gap.min() > -1e-3 and gap.max() < 1e-4
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, gap in [{gap.min() * 1e3:.3f}, {gap.max() * 1e3:.3f}] mm, peak magnetic force {fmax:.2f} N",
        {"min_gap": float(gap.min()), "peak_force": fmax},
    )


def strong_tiny_gap() -> Outcome:
    ini = _initial()
    offset = ini["axis"] * (ini["contact_distance"] + 1e-4)  # 0.1 mm gap
    ds = api.run(
        "guidance",
        {"parts.target.offset": _mm(offset), "parts.target.params.remanence": "1.48 T"},
        stop_time=0.03,
    )
    ct = float(ds["contact_time"])
    pen = -float(ds["gap"].values.min())
    ok = ds.attrs["status"] == "ok" and _finite(ds) and np.isfinite(ct) and ct < 5e-3 and pen < 2e-3
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, contact at {ct * 1e3:.3f} ms, largest penetration {pen * 1e3:.3f} mm",
        {"contact_time": ct, "penetration": pen},
    )


def zero_damping() -> Outcome:
    common = {
        "parts.finger.params.d_flex": "0 N.m.s/rad",
        "parts.finger.params.d_lat": "0 N.m.s/rad",
        "parts.magnetics.contact_damping": "0 N.s/m",
        "parts.coil.voltage": "0 V",
    }
    eq = api.run("guidance", common, stop_time=5e-4)
    ds = api.run("guidance", {**common, "parts.finger.initial": "straight"}, stop_time=0.1)
    E = ds["finger__mechanical_energy"].values
    swing = float(E[0] - eq["finger__mechanical_energy"].values[0])  # energy of the oscillation
    drift = float(np.max(np.abs(E - E[0]))) / swing
    ok = ds.attrs["status"] == "ok" and _finite(ds) and swing > 0 and drift < 1e-3
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, energy drift {drift:.2e} of the oscillation energy {swing * 1e3:.3g} mJ",
        {"energy_drift": drift},
    )


def over_limit() -> Outcome:
    ds = api.run(
        "guidance",
        {
            "parts.coil.voltage": "40 V",
            "parts.coil.params.C_th": "0.05 J/K",
            "parts.coil.limit_policy": "stop",
        },
        stop_time=0.2,
    )
    events = json.loads(ds.attrs["events"])
    margin = float(ds["min_temperature_margin"])
    ok = (
        ds.attrs["status"] == "stopped"
        and ds.attrs["limit_violated"] == 1
        and "limit_violated:coil.temperature_margin" in events
        and -2.0 < margin < 0.0
        and _finite(ds)
    )
    return Outcome(
        ok,
        f"status {ds.attrs['status']} at {float(ds['time'][-1]) * 1e3:.1f} ms, min margin {margin:.2f} K",
        {"min_margin": margin},
    )


def zero_current() -> Outcome:
    ds = api.run("guidance", {"parts.coil.voltage": "0 V"}, stop_time=0.05)
    fmax = float(np.max(np.abs(ds["magnetic_force"].values)))
    exc = _tip_excursion(ds)
    # 0 up to round-off: one CVODE system (the monolithic default) pivots the coil's rows with the
    # finger's in its LU, so the coil current at 0 V is 0 to about 1e-50 A, not exactly
    ok = ds.attrs["status"] == "ok" and _finite(ds) and fmax <= 1e-30 and exc < 1e-6
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, max |F| = {fmax:g} N, tip excursion {exc * 1e9:.3g} nm",
        {"force": fmax, "tip_excursion": exc},
    )


def far_apart() -> Outcome:
    ds = api.run("guidance", {"parts.target.offset": "[2000, 1000, 400] mm"}, stop_time=0.05)
    fmax = float(np.max(np.linalg.norm(ds["magnetic_force"].values, axis=1)))
    exc = _tip_excursion(ds)
    ok = (
        ds.attrs["status"] == "ok"
        and _finite(ds)
        and fmax < 1e-5
        and exc < 1e-5
        and not np.isfinite(float(ds["contact_time"]))
    )
    return Outcome(
        ok,
        f"status {ds.attrs['status']}, max |F| = {fmax:.2e} N, tip excursion {exc * 1e6:.3g} um",
        {"force": fmax, "tip_excursion": exc},
    )


STIFF = linear.Oscillator(lam=1.0, omega=1000.0, x10=1.0, x20=0.0)


def jacobi_unstable() -> Outcome:
    base = MasterSettings(step=2e-3, stop_time=0.06)
    jac = linear.simulate(STIFF, dataclasses.replace(base, algorithm="jacobi"), rtol=1e-8)
    new = linear.simulate(STIFF, dataclasses.replace(base, algorithm="newton"), rtol=1e-8)
    ada = linear.simulate(
        STIFF,
        dataclasses.replace(base, algorithm="gauss-seidel", extrapolation=2, adaptive=True, tolerance=1e-4),
        rtol=1e-8,
    )
    amp = float(np.max(np.abs(np.column_stack([new.outputs["a.y"], new.outputs["b.y"]]))))
    err = linear.error(STIFF, ada)
    named = all(s in jac.message for s in ("unit '", "variable '", "t = ", "diverges"))
    ok = (
        jac.status == "failed"
        and named
        and new.status == "ok"
        and amp <= 1.0 + 1e-9
        and ada.status == "ok"
        and err < 1e-2
    )
    return Outcome(
        ok,
        f"jacobi: {jac.status} ({jac.message.split(':')[0]}); newton: {new.status}, max |x| {amp:.3f}; "
        f"adaptive: {ada.status}, error {err:.1e} in {ada.stats['macro_steps']} steps",
        {"adaptive_error": err},
    )


CASES = [
    Case(
        "fast_coil",
        "coil L/R = 0.5 us, 1000x shorter than the 0.5 ms macro step",
        "ok; current = V/R(T) to 1e-6; < 60 integrator steps per macro step (stiff BDF)",
        fast_coil,
    ),
    Case(
        "stiff_finger",
        "finger joints 1000x stiffer (k_flex 300, k_lat 900 N.m/rad)",
        "ok; finite; tip moves < 0.1 mm",
        stiff_finger,
    ),
    Case(
        "contact_start",
        "magnets start at the contact distance (largest dipole force)",
        "ok; stays in contact: gap in (-1 mm, 0.1 mm)",
        contact_start,
    ),
    Case(
        "strong_tiny_gap",
        "target remanence 1.48 T across a 0.1 mm gap",
        "ok; contact within 5 ms; penetration < 2 mm (about force / stiffness = 23 N / 2e4 N/m)",
        strong_tiny_gap,
    ),
    Case(
        "zero_damping",
        "no joint or contact damping, coil off, finger released straight at 10 kPa",
        "ok; energy drift < 1e-3 of the oscillation energy (reported)",
        zero_damping,
    ),
    Case(
        "over_limit",
        "40 V on a 0.05 J/K winding, limit_policy = stop",
        "stopped at the first step past 130 degC; violation in events; margin in (-2, 0) K",
        over_limit,
    ),
    Case("zero_current", "coil at 0 V", "ok; magnetic force 0 (< 1e-30 N); tip moves < 1 um", zero_current),
    Case("far_apart", "target 2.27 m away", "ok; |F| < 1e-5 N; no contact; tip moves < 10 um", far_apart),
    Case(
        "jacobi_unstable",
        "split oscillator, omega = 1000 rad/s, macro step 2 ms (omega h = 2)",
        "jacobi: failed, naming unit, variable, time; newton completes, |x| <= 1; adaptive completes, error < 1e-2",
        jacobi_unstable,
    ),
]


def run_all(log: Callable[[str], None] = print) -> list[tuple[Case, Outcome]]:
    out = []
    for case in CASES:
        try:
            outcome = case.run()
        except Exception as exc:  # a crash is a failed case, reported as such
            outcome = Outcome(False, f"raised {type(exc).__name__}: {exc}")
        log(f"{'PASS' if outcome.passed else 'FAIL'}  {case.name:16s} {outcome.observed}")
        out.append((case, outcome))
    return out


def markdown(rows: list[tuple[Case, Outcome]]) -> str:
    lines = ["| case | what | expected | observed | |", "|---|---|---|---|---|"]
    for case, o in rows:
        lines.append(
            f"| {case.name} | {case.description} | {case.expected} | {o.observed} | {'pass' if o.passed else 'FAIL'} |"
        )
    return "\n".join(lines)


__all__ = ["CASES", "Case", "Outcome", "markdown", "run_all"]
