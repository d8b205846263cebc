"""The Python API mirroring the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import xarray as xr

from cosim.assembly import builder, results
from cosim.config import scene as scene_mod
from cosim.config import timescales
from cosim.core import limits
from cosim.errors import CosimError, InputError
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
    accept_inaccurate: bool = False,
    allow_large: bool = False,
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
    A fixed macro step longer than the scene's fastest coupled time scale is an
    :class:`~cosim.errors.InputError` unless ``accept_inaccurate``; then the run goes ahead with
    status ``inaccurate`` (docs/reliability.md).  More than
    :data:`cosim.core.limits.MAX_MACRO_STEPS` macro steps is a one-line error unless ``allow_large``.
    A path ending in ``.ssp`` is an SSP archive (``cosim export``): its components run as
    co-simulation FMU units with its connections and settings (docs/export.md).
    """
    if isinstance(scene, (str, Path)) and str(scene).endswith(".ssp"):
        return _run_ssp(
            Path(scene), overrides, algorithm, step, stop_time, extrapolation, adaptive, tolerance, schedule
        )
    sc = scene if isinstance(scene, scene_mod.Scene) else scene_mod.load(scene, overrides)
    if sc.analysis is not None:
        from cosim.analysis import analyses

        ds = analyses.run(sc)
        ds.attrs["versions"] = json.dumps(builder.versions(), sort_keys=True)
        ds.attrs["scene_overrides"] = json.dumps(overrides or {}, sort_keys=True)
        return ds
    _check_cost(sc, step, stop_time, allow_large)
    assembly = builder.assemble(sc, stop_time=stop_time)
    settings = _settings(assembly, sc, algorithm, step, stop_time, extrapolation, adaptive, tolerance)
    replay = None
    if schedule is not None:
        from cosim.schedule import replay as replay_mod

        replay = replay_mod.load(schedule)
        replay_mod.check_scene(replay, sc.name, sc.text)
        replay_unit = replay_mod.attach_schedule(assembly, replay, str(replay.attrs["coil"]))
    too_long = _time_scale_check(sc, assembly, settings, accept_inaccurate)
    from cosim.analysis import preflight

    preflight.check_bodies(sc, assembly, settings)  # coincident or overlapping bodies, before any step
    result = builder.simulate(assembly, settings)
    if too_long and result.status in ("ok", "inaccurate"):
        result.status = "inaccurate"
        result.message = f"{result.message}; {too_long}" if result.message else too_long
    requested, settings.algorithm = settings.algorithm, result.algorithm or settings.algorithm
    x_requested, settings.extrapolation = settings.extrapolation, result.extrapolation
    attrs = _run_attrs(sc, assembly, settings, overrides)
    attrs["algorithm_requested"] = requested  # "auto" and what it chose: attrs["algorithm"]
    # the scene's order, or "default" (MasterSettings.resolved: what ran is attrs["extrapolation"])
    attrs["extrapolation_requested"] = "default" if x_requested is None else str(x_requested)
    from cosim.analysis import outcomes

    ds = outcomes.describe(assembly, results.to_dataset(result, attrs, sc.report))
    if replay is not None:
        ds = replay_mod.describe(ds, replay, assembly, replay_unit.name)
    return ds


def _run_ssp(
    path: Path,
    overrides: dict[str, Any] | None,
    algorithm: str | None,
    step: float | None,
    stop_time: float | None,
    *unsupported: Any,
) -> xr.Dataset:
    """``run`` of an SSP archive: only the algorithm, the step and the stop time can be changed."""
    from cosim.export import ssp_run

    if overrides or any(v is not None for v in unsupported):
        raise CosimError(
            f"{path}: an SSP archive takes only --algorithm, --step and --stop-time "
            "(export the scene again to change anything else)"
        )
    return ssp_run.run(path, algorithm=algorithm, step=step, stop_time=stop_time)


def _check_cost(sc: scene_mod.Scene, step: float | None, stop_time: float | None, allow_large: bool) -> None:
    """A finite, positive step and stop time, and at most ``MAX_MACRO_STEPS`` steps (before anything is built)."""
    for name, value in (("--step", step), ("--stop-time", stop_time)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise CosimError(f"{name} must be a positive finite number of seconds, got {value}")
    h = step if step is not None else float((sc.master or {})["step"])
    t_end = stop_time if stop_time is not None else float(sc.scene["stop_time"])
    limits.check_steps(t_end / h, allow_large, f"run of scene {sc.name}")


def _time_scale_check(
    sc: scene_mod.Scene, assembly: builder.Assembly, settings: MasterSettings, accept: bool
) -> str:
    """The macro step against the scene's fastest coupled time scale (:mod:`cosim.config.timescales`):
    an error, or (``accept``) the reason the run will be marked ``inaccurate``; empty when it resolves it."""
    if settings.adaptive:
        return ""  # the adaptive step finds its own
    # A monolithic run has no coupling error, but its events are located on the step's grid: the contact
    # and coil scales apply to it too (guidance at 0.1 s would put contact at 185 ms, not 104).  The
    # finger's own modes only matter where its force is held over the step: co-simulation.
    from cosim.master import monolithic

    values = {name: p.values for name, p in assembly.parameter_sets.items()}
    resolved = monolithic.resolve(settings, assembly.units, assembly.connections, assembly.fixed_inputs)
    blocks = {} if resolved == "monolithic" else assembly.blocks
    scales = timescales.coupled(sc.parts, sc.connections, values, blocks)
    reason = timescales.check_step(settings.step, scales)
    if reason and not accept:
        raise InputError(sc.source, "master.step", f"{reason} (or --accept-inaccurate)")
    return reason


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
