"""Self-describing results: xarray Datasets written to HDF5 via h5netcdf (docs/physics.md, "Results contract").

The dataset contract of a run (other tools read these names):

* dimension ``time`` [s]; ``xyz`` for vectors;
* ``tip_position`` (time, xyz) [m], ``gap`` (time) [m] (distance between the
  two magnetic element centres minus their contact distance, 0 at contact),
  ``coil_current`` [A], ``coil_temperature`` [K], ``magnetic_force``
  (time, xyz) [N] on the fingertip element;
* scalars ``contact_time`` [s] (NaN without contact), ``final_gap`` [m],
  ``peak_coil_temperature`` [K], ``min_temperature_margin`` [K];
* every unit output as ``<unit>__<port>``;
* attrs: ``scene_text``, ``scene_name``, ``algorithm``, ``macro_step``,
  ``stop_time``, ``status``, ``message``, ``wall_time``, statistics,
  ``versions`` (JSON), ``fmu_sha256`` (JSON), ``parameter_sources`` (JSON),
  ``omitted_parts`` and ``omission_bounds`` (JSON).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim.core import files
from cosim.core.events import contact_time
from cosim.master import Result
from cosim.parts import REGISTRY
from cosim.parts.base import series

LONG_NAMES = {
    "tip_position": "position of the fingertip magnetic element",
    "magnetic_force": "dipole force on the fingertip element",
}
"""The generic ``[report]`` endpoints ``tip`` and ``force``; every other report key belongs to a
part type (:attr:`cosim.parts.base.PartType.report`)."""


def _report(
    result: Result,
    report: dict[str, Any],
    data_vars: dict[str, Any],
    scalars: dict[str, tuple[Any, str, str]],
) -> None:
    """The contract variables and summary metrics a scene's ``[report]`` asks for."""
    out, units = result.outputs, result.units
    for name, key in (("tip_position", report["tip"]), ("magnetic_force", report["force"])):
        if key:
            data_vars[name] = series(out[key], units[key], LONG_NAMES[name])
    for part_type in REGISTRY.values():
        if part_type.report is not None and report.get(part_type.report_key):
            part_type.report(result, report[part_type.report_key], report, data_vars, scalars)


def to_dataset(result: Result, attrs: dict[str, Any], report: dict[str, Any] | None) -> xr.Dataset:
    """Build the run dataset from a master result, run attributes and the scene's report section."""
    data_vars: dict[str, Any] = {}
    for key, values in result.outputs.items():
        unit, port = key.split(".", 1)
        data_vars[f"{unit}__{port}"] = series(values, result.units[key], f"{unit} output {port}")
    scalars: dict[str, tuple[Any, str, str]] = {}
    if report is not None:
        _report(result, report, data_vars, scalars)
    for name, (value, unit, long_name) in scalars.items():
        data_vars[name] = ((), value, {"units": unit, "long_name": long_name})
    ds = xr.Dataset(
        data_vars,
        coords={
            "time": ("time", result.time, {"units": "s", "long_name": "time"}),
            "xyz": ("xyz", np.array(["x", "y", "z"]), {"long_name": "Cartesian component"}),
        },
    )
    ds.attrs.update(_clean_attrs(attrs))
    ds.attrs["status"] = result.status
    ds.attrs["message"] = result.message
    ds.attrs["wall_time"] = result.wall_time
    for key, value in result.stats.items():
        ds.attrs[key] = value
    ds.attrs["events"] = json.dumps(result.events, sort_keys=True)
    ds.attrs["limit_violated"] = int(any(k.startswith("limit_violated") for k in result.events))
    return ds


def _clean_attrs(attrs: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in attrs.items():
        if isinstance(value, bool):
            out[key] = int(value)
        elif isinstance(value, (dict, list, tuple)):
            out[key] = json.dumps(value, sort_keys=True)
        elif value is None:
            out[key] = ""
        else:
            out[key] = value
    return out


LOCK_WAIT_SECONDS = 10.0
"""How long :func:`write` waits for another process writing the same path (e.g. a second run) [s]."""


def to_bytes(ds: xr.Dataset) -> bytes | memoryview:
    """``ds`` as the bytes of an HDF5 file (netCDF-4 layout via h5netcdf), built in memory.

    Never through an HDF5 file on disk: when HDF5's own write or close fails (a full disk), h5py
    keeps a half-closed file whose later close (xarray's file-manager finaliser) segfaults.
    Dask's synchronous scheduler for the call: with a Dask client active, xarray would otherwise
    take a distributed lock named after the in-memory buffer, which the scheduler does not know."""
    try:
        import dask
    except ImportError:
        return ds.to_netcdf(engine="h5netcdf", invalid_netcdf=False)
    with dask.config.set(scheduler="synchronous"):
        return ds.to_netcdf(engine="h5netcdf", invalid_netcdf=False)


def write(ds: xr.Dataset, path: str | Path, lock: bool = True) -> Path:
    """Write ``ds`` to HDF5 at ``path`` (a regular file, or a new one); returns the path.

    The file is serialised in memory (:func:`to_bytes`) and written atomically
    (:func:`cosim.core.files.atomic_write_bytes`: per-process temporary name, fsync, rename), so
    ``path`` is always the old file or the new one.  ``lock``: hold the path's lock while writing
    (waits up to :data:`LOCK_WAIT_SECONDS` for another writer).  A path that cannot be an output, a
    full disk or a read-only directory is one :class:`~cosim.errors.OutputError` line."""
    target = files.check_output(path, "dataset")
    data = to_bytes(ds)
    if not lock:
        return files.atomic_write_bytes(target, data, "dataset")
    with files.lock(target, "dataset", wait=LOCK_WAIT_SECONDS):
        return files.atomic_write_bytes(target, data, "dataset")


def read(path: str | Path) -> xr.Dataset:
    """Open a result written by :func:`write` (loaded into memory, file closed); only regular files."""
    path = files.check_input(path, "dataset")
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


__all__ = ["contact_time", "read", "to_dataset", "write"]
