"""Self-describing results: xarray Datasets written to HDF5 via h5netcdf (DESIGN §6).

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

from .master import Result

LONG_NAMES = {
    "tip_position": "position of the fingertip magnetic element",
    "gap": "centre distance minus contact distance of the contact pair",
    "coil_current": "coil current",
    "coil_temperature": "coil winding temperature",
    "magnetic_force": "dipole force on the fingertip element",
}


def contact_time(t: np.ndarray, gap: np.ndarray) -> float:
    """First time [s] the gap reaches 0 (linear interpolation), NaN if never."""
    hit = np.nonzero(gap <= 0.0)[0]
    if not len(hit):
        return float("nan")
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    g0, g1 = gap[k - 1], gap[k]
    return float(t[k - 1] + (t[k] - t[k - 1]) * g0 / (g0 - g1))


def _var(data: np.ndarray, unit: str, long_name: str) -> tuple[tuple[str, ...], np.ndarray, dict[str, str]]:
    if data.shape[1] == 3:
        return ("time", "xyz"), data, {"units": unit, "long_name": long_name}
    if data.shape[1] == 1:
        return ("time",), data[:, 0], {"units": unit, "long_name": long_name}
    return ("time", f"n{data.shape[1]}"), data, {"units": unit, "long_name": long_name}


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
            data_vars[name] = _var(out[key], units[key], LONG_NAMES[name])
    if report["contact_pair"]:
        a, b = report["contact_pair"]
        key = next(k for k in out if k.endswith(f".gap_{a}_{b}") or k.endswith(f".gap_{b}_{a}"))
        gap = out[key][:, 0]
        data_vars["gap"] = _var(out[key], units[key], LONG_NAMES["gap"])
        ct = contact_time(result.time, gap)
        scalars["contact_time"] = (ct, "s", "first time the gap reaches zero (NaN: no contact)")
        scalars["final_gap"] = (float(gap[-1]), "m", "gap at the end of the run")
    if report["coil"]:
        coil = report["coil"]
        for name in ("coil_current", "coil_temperature"):
            key = f"{coil}.{name.removeprefix('coil_')}"
            data_vars[name] = _var(out[key], units[key], LONG_NAMES[name])
        T = out[f"{coil}.temperature"][:, 0]
        margin = out[f"{coil}.temperature_margin"][:, 0]
        scalars["peak_coil_temperature"] = (float(T.max()), "K", "highest winding temperature")
        scalars["min_temperature_margin"] = (
            float(margin.min()),
            "K",
            "smallest T_limit - T (negative: limit violated)",
        )
    if report["tips"]:
        a, b = report["tips"]
        pa, pb = out[f"{a}.tip_position"], out[f"{b}.tip_position"]
        for name, p in ((a, pa), (b, pb)):
            data_vars[f"{name}_tip_position"] = _var(p, "m", f"{name} fingertip element position")
        dist = np.linalg.norm(pb - pa, axis=1)
        data_vars["tip_distance"] = (
            ("time",),
            dist,
            {"units": "m", "long_name": "distance between the fingertip elements"},
        )
        scalars["initial_tip_distance"] = (float(dist[0]), "m", "tip distance at the start")
        scalars["final_tip_distance"] = (float(dist[-1]), "m", "tip distance at the end of the run")
    if report["plate"]:
        plate = report["plate"]
        height = out[f"{plate}.height"][:, 0]
        data_vars["plate_height"] = (
            ("time",),
            height,
            {"units": "m", "long_name": "plate bottom above the table"},
        )
        data_vars["table_force"] = _var(
            out[f"{plate}.table_force"], "N", "normal force of the table on the plate"
        )
        lifted = bool(np.max(height) > LIFT_HEIGHT)
        scalars["lift"] = (lifted, "1", f"the plate rose more than {LIFT_HEIGHT * 1e3:g} mm off the table")


LIFT_HEIGHT = 1e-3
"""A plate counts as lifted when it rises this far [m] off the table."""


def to_dataset(result: Result, attrs: dict[str, Any], report: dict[str, Any] | None) -> xr.Dataset:
    """Build the run dataset from a master result, run attributes and the scene's report section."""
    data_vars: dict[str, Any] = {}
    for key, values in result.outputs.items():
        unit, port = key.split(".", 1)
        data_vars[f"{unit}__{port}"] = _var(values, result.units[key], f"{unit} output {port}")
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


def write(ds: xr.Dataset, path: str | Path) -> Path:
    """Write ``ds`` to HDF5 (netCDF-4 layout via h5netcdf); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    ds.to_netcdf(tmp, engine="h5netcdf", invalid_netcdf=False)
    tmp.replace(path)
    return path


def read(path: str | Path) -> xr.Dataset:
    """Open a result written by :func:`write` (loaded into memory, file closed)."""
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()
