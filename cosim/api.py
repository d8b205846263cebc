"""The Python API mirroring the CLI."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import xarray as xr

from cosim.assembly import builder, results
from cosim.config import scene as scene_mod
from cosim.errors import CosimError
from cosim.master import ALGORITHMS, MasterSettings, apply_scene_settings


def run(
    scene: str | Path | scene_mod.Scene,
    overrides: dict[str, Any] | None = None,
    algorithm: str | None = None,
    step: float | None = None,
    stop_time: float | None = None,
    extrapolation: int | None = None,
    adaptive: bool | None = None,
    tolerance: float | None = None,
    schedule: str | Path | xr.Dataset | None = None,
) -> xr.Dataset:
    """Run a scene and return its dataset.

    ``scene``: a bundled scene name (``"guidance"``), a path to a scene file or
    a loaded :class:`~cosim.config.scene.Scene`.  ``overrides``: ``{"parts.coil.voltage":
    "12 V"}``-style edits applied before validation.  ``algorithm``, ``step`` [s]
    and ``stop_time`` [s] override the scene's master settings, and so do
    ``extrapolation`` (0, 1, 2), ``adaptive`` and its ``tolerance``
    (docs/numerics.md; every other ``[master]`` key through ``overrides``,
    e.g. ``{"master.coupling_tolerance": 1e-8}``).
    A failed run (divergence, FMU error) returns the partial dataset with
    ``attrs["status"] == "failed"`` and the diagnosis in ``attrs["message"]``.
    ``schedule``: a schedule dataset (or its file) from :func:`schedule` to replay: the
    coil's voltage follows it and the dataset's ``schedule_verification`` attribute holds the
    comparison with the prediction and the constraint checks (docs/scheduling.md).
    """
    sc = scene if isinstance(scene, scene_mod.Scene) else scene_mod.load(scene, overrides)
    if sc.analysis is not None:
        from cosim.analysis import analyses

        ds = analyses.run(sc)
        ds.attrs["versions"] = json.dumps(builder.versions(), sort_keys=True)
        ds.attrs["scene_overrides"] = json.dumps(overrides or {}, sort_keys=True)
        return ds
    assembly = builder.assemble(sc, stop_time=stop_time)
    settings = _settings(assembly, sc, algorithm, step, stop_time, extrapolation, adaptive, tolerance)
    replay = None
    if schedule is not None:
        from cosim.schedule import replay as replay_mod

        replay = replay_mod.load(schedule)
        replay_unit = replay_mod.attach_schedule(assembly, replay, str(replay.attrs["coil"]))
    result = builder.simulate(assembly, settings)
    attrs = _run_attrs(sc, assembly, settings, overrides)
    from cosim.analysis import outcomes

    ds = outcomes.describe(assembly, results.to_dataset(result, attrs, sc.report))
    if replay is not None:
        ds = replay_mod.describe(ds, replay, assembly, replay_unit.name)
    return ds


def _settings(
    assembly: builder.Assembly,
    sc: scene_mod.Scene,
    algorithm: str | None,
    step: float | None,
    stop_time: float | None,
    extrapolation: int | None,
    adaptive: bool | None,
    tolerance: float | None,
) -> MasterSettings:
    """The master settings of a run: the scene's, with the caller's overrides checked."""
    settings = apply_scene_settings(assembly.settings, sc.master)
    for key, value in (("extrapolation", extrapolation), ("adaptive", adaptive), ("tolerance", tolerance)):
        if value is not None:
            setattr(settings, key, value)
    if algorithm is not None:
        if algorithm not in ALGORITHMS:
            raise CosimError(f"unknown algorithm '{algorithm}' (expected {', '.join(ALGORITHMS)})")
        settings.algorithm = algorithm
    if step is not None:
        if not step > 0:
            raise CosimError(f"macro step must be positive, got {step} s")
        settings.step = step
    if stop_time is not None:
        if not stop_time > 0:
            raise CosimError(f"stop time must be positive, got {stop_time} s")
        settings.stop_time = stop_time
    return settings


def _run_attrs(
    sc: scene_mod.Scene,
    assembly: builder.Assembly,
    settings: MasterSettings,
    overrides: dict[str, Any] | None,
) -> dict[str, Any]:
    """The provenance of a run: scene, settings, versions, FMU checksums, parameter sources."""
    master = sc.master or {}
    attrs = {
        "scene_name": sc.name,
        "scene_source": sc.source,
        "scene_text": sc.text,
        "scene_overrides": overrides or {},
        "algorithm": settings.algorithm,
        "macro_step": settings.step,
        "stop_time": settings.stop_time,
        "rtol": float(master["rtol"]),
        "integrator": str(master["integrator"]),
        "versions": builder.versions(),
        "fmu_sha256": {name: f.sha256 for name, f in assembly.fmus.items()},
        "fmu_files": {name: f.path.name for name, f in assembly.fmus.items()},
        "parameter_sets": {n: p.name for n, p in assembly.parameter_sets.items()},
        "parameter_sources": {n: p.sources for n, p in assembly.parameter_sets.items()},
        "parameter_values": {n: p.values for n, p in assembly.parameter_sets.items()},
        "initial_poses": assembly.initial,
        "omitted_parts": assembly.omitted_parts,
        "omission_bounds": assembly.omission_bounds,
        "claim": sc.scene["claim"],
    }
    attrs.update(settings.describe())  # the co-simulation algorithm and its settings
    return attrs


def schedule(
    scene: str | Path | scene_mod.Scene, overrides: dict[str, Any] | None = None, verbose: bool = False
) -> xr.Dataset:
    """The optimal current schedule of a scene with a ``[schedule]`` table (docs/scheduling.md).

    Returns the schedule dataset (prediction, decision grid, baselines, solver status); an
    infeasible request raises :class:`~cosim.errors.CosimError` naming the constraint."""
    from cosim.schedule import optimise as schedule_mod
    from cosim.schedule import report as schedule_report

    sc = scene if isinstance(scene, scene_mod.Scene) else scene_mod.load(scene, overrides)
    ds = schedule_report.to_dataset(schedule_mod.optimise(sc, verbose=verbose))
    ds.attrs["scene_overrides"] = json.dumps(overrides or {}, sort_keys=True)
    return ds
