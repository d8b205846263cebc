"""The storage of a study: the per-case journal and the study dataset (docs/studies.md, "The dataset", "Resuming").

Every finished case is one small JSON file ``OUT.h5.cases/case-NNNNNN.json``,
written atomically (:func:`cosim.core.files.atomic_write_text`: a temporary file, fsynced,
renamed over the final name), so a killed process leaves either the whole case or nothing.
JSON, not netCDF: the study process writes one per finished case while the workers run, and
a netCDF file costs about 40 ms to write against 1.4 ms (measured; on cases of 0.2 s that was a
fifth of a core); Python writes every float as its shortest round-trip repr, so the numbers
come back bit for bit (NaN and infinities as ``NaN``/``Infinity``).  The study file ``OUT.h5`` is
built from the finished cases (:func:`dataset`) and also written atomically.
Both carry the study's fingerprint: a journal or a file of another study is
never mixed in.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim.assembly import results
from cosim.core import files
from cosim.errors import CosimError
from cosim.study.schema import Study

STATUS_LONG_NAME = (
    "case status: ok, failed (see message), stopped (limit policy 'stop'), inaccurate (coupling error "
    "estimate above master.accuracy, see message), error (an internal error: "
    "the message holds its traceback), pending (not run yet)"
)

# ---------------------------------------------------------------------------------------------- journal


def write_atomic(ds: xr.Dataset, path: Path) -> Path:
    """Write ``ds`` to ``path`` so that ``path`` is always the old or the new file, never a torn one
    (:func:`cosim.assembly.results.write`: serialised in memory, a per-process temporary file in the
    same directory, fsynced, renamed over ``path``).  No lock of its own: the study holds the lock
    of its store (:func:`cosim.study.runner.study`)."""
    return results.write(ds, path, lock=False)


class Journal:
    """One JSON file per finished case in ``OUT.h5.cases/``, each written atomically."""

    def __init__(self, out: Path, fingerprint: str) -> None:
        self.dir = out.with_name(out.name + ".cases")
        self.fingerprint = fingerprint

    def _path(self, index: int) -> Path:
        return self.dir / f"case-{index:06d}.json"

    def load(self, source: str) -> dict[int, dict[str, Any]]:
        if not self.dir.exists():
            return {}
        stamp = self.dir / "fingerprint"
        if stamp.exists() and stamp.read_text().strip() != self.fingerprint:
            raise CosimError(
                f"{self.dir} holds another study than {source}: delete it or choose another --out"
            )
        records = {}
        for path in sorted(self.dir.glob("case-*.json")):
            try:
                doc = json.loads(path.read_text())
                if doc.get("fingerprint") != self.fingerprint:
                    continue
                rec = _record_from(doc)
            except (OSError, ValueError, KeyError, TypeError):
                continue  # cannot happen with atomic writes; a damaged file is simply run again
            records[rec["index"]] = rec
        return records

    def write(self, rec: dict[str, Any]) -> None:
        """The finished case ``rec`` (:func:`cosim.study.runner.run_case`'s record with its session),
        atomically; units are the study file's business (its metrics carry them)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        stamp = self.dir / "fingerprint"
        if not stamp.exists():
            files.atomic_write_text(stamp, self.fingerprint + "\n", "study journal fingerprint")
        doc = {
            "fingerprint": self.fingerprint,
            "index": int(rec["index"]),
            "status": str(rec["status"]),
            "message": str(rec["message"]),
            "wall_time": float(rec["wall_time"]),  # [s]
            "session": int(rec["session"]),
            "metrics": {m: float(v) for m, v in rec["metrics"].items()},
            "series": {
                v: {"shape": list(np.shape(arr)), "values": np.asarray(arr, dtype=float).ravel().tolist()}
                for v, arr in rec["series"].items()
            },
        }
        files.atomic_write_text(self._path(rec["index"]), json.dumps(doc), "study journal")

    def remove(self) -> None:
        if self.dir.exists():
            for path in self.dir.iterdir():
                path.unlink()  # case files, the fingerprint and temporary files of killed writers
            self.dir.rmdir()


def _record_from(doc: dict[str, Any]) -> dict[str, Any]:
    """A case record from its journal document (:meth:`Journal.write`)."""
    return {
        "index": int(doc["index"]),
        "status": str(doc["status"]),
        "message": str(doc["message"]),
        "wall_time": float(doc["wall_time"]),
        "session": int(doc["session"]),
        "metrics": {str(m): float(v) for m, v in doc["metrics"].items()},
        "series": {
            str(v): np.array(d["values"], dtype=float).reshape(d["shape"]) for v, d in doc["series"].items()
        },
    }


def records_from_file(path: Path, st: Study) -> dict[int, dict[str, Any]]:
    """The finished cases of a study file written by an earlier (maybe interrupted) run."""
    try:
        ds = results.read(path)
    except (OSError, ValueError) as exc:
        raise CosimError(
            f"{path}: not a readable study file ({exc}): delete it or choose another --out"
        ) from None
    if ds.attrs.get("fingerprint") != st.fingerprint:
        raise CosimError(f"{path} holds another study than {st.source}: delete it or choose another --out")
    n = len(st.cases)
    lead = len(st.shape)

    def flat(name: str) -> np.ndarray:
        arr = ds[name].values
        return arr.reshape((n,) + arr.shape[lead:])

    status, message = flat("status"), flat("message")
    wall, session = flat("wall_time"), flat("session")
    metrics = {m: flat(m) for m in st.metrics if m in ds}
    series = {v: flat(v) for v in st.timeseries if v in ds}
    out = {}
    for i in range(n):
        if str(status[i]) == "pending":
            continue
        out[i] = {
            "index": i,
            "status": str(status[i]),
            "message": str(message[i]),
            "wall_time": float(wall[i]),
            "session": int(session[i]),
            "metrics": {m: float(a[i]) for m, a in metrics.items()},
            "series": {v: a[i] for v, a in series.items()},
        }
    return out


# ---------------------------------------------------------------------------------------------- dataset


def _parameter_coords(st: Study) -> dict[str, Any]:
    """The coordinates of the swept parameters (and ``case``, ``xyz`` where needed): on their own
    dimension (grid; a vector parameter by its level, with the vectors as ``NAME_vector``) or on
    ``case``; a derived coordinate (``aux``) on the same dimension."""
    n = len(st.cases)
    grid = st.design == "grid"
    coords: dict[str, Any] = {}
    if not grid:
        coords["case"] = ("case", np.arange(n), {"units": "1", "long_name": "case number"})
    for p in st.parameters:
        a = {"units": p.unit, "long_name": p.long_name, "scene_key": p.key}
        pdims = (p.name,) if grid else ("case",)
        values = p.coord if grid else [p.coord[lv[0]] for lv in st.levels]
        if p.kind == "vector" and grid:
            coords[p.name] = (
                p.name,
                np.arange(len(p.coord)),
                {"units": "1", "long_name": f"level of {p.key}"},
            )
            coords[f"{p.name}_vector"] = ((p.name, "xyz"), np.asarray(values, dtype=float), a)
        elif p.kind == "vector":
            coords[p.name] = (("case", "xyz"), np.asarray(values, dtype=float), a)
        else:
            coords[p.name] = (pdims, np.asarray(values, dtype=object if p.kind == "str" else None), a)
        if p.aux:
            aux_values = p.aux["values"] if grid else [p.aux["values"][lv[0]] for lv in st.levels]
            arr = np.asarray(aux_values, dtype=float)
            coords[p.aux["key"]] = (
                pdims + (("xyz",) if arr.ndim == 2 else ()),
                arr,
                {"units": p.aux["unit"], "long_name": p.aux["long_name"]},
            )
    if any(isinstance(v[0], tuple) and "xyz" in v[0] for v in coords.values()):
        coords["xyz"] = ("xyz", np.array(["x", "y", "z"]), {"long_name": "Cartesian component"})
    return coords


def _gather(
    st: Study, records: dict[int, dict[str, Any]], meta: dict[str, Any]
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The records as flat arrays over the cases (in case order): ``status``, ``message``,
    ``wall_time`` and ``session`` (pending, "", NaN and 0 for cases not run), the metrics
    (NaN: none) and the time series (NaN-filled to their full shape)."""
    n = len(st.cases)
    case = {
        "status": np.array(["pending"] * n, dtype=object),
        "message": np.array([""] * n, dtype=object),
        "wall_time": np.full(n, np.nan),
        "session": np.zeros(n, dtype=np.int64),
    }
    metrics = {m: np.full(n, np.nan) for m in st.metrics}
    series = {v: np.full((n,) + meta["series"][v]["shape"], np.nan) for v in st.timeseries}
    for i, rec in records.items():
        for name in ("status", "message", "wall_time", "session"):
            case[name][i] = rec[name]
        for m in st.metrics:
            metrics[m][i] = rec["metrics"].get(m, np.nan)
        for v in st.timeseries:
            if v in rec["series"]:
                series[v][i] = rec["series"][v]
    return case, metrics, series


def _case_variables(st: Study, dims: tuple[str, ...], case: dict[str, np.ndarray]) -> dict[str, Any]:
    """``status``, ``message``, ``wall_time``, ``session`` and (grid) ``case_index`` on the study's
    dimensions."""
    shape = st.shape
    data: dict[str, Any] = {
        "status": (dims, case["status"].reshape(shape), {"units": "1", "long_name": STATUS_LONG_NAME}),
        "message": (
            dims,
            case["message"].reshape(shape),
            {"units": "1", "long_name": "why a case failed or stopped"},
        ),
        "wall_time": (
            dims,
            case["wall_time"].reshape(shape),
            {"units": "s", "long_name": "wall time of the case (load, assemble, run)"},
        ),
        "session": (
            dims,
            case["session"].reshape(shape),
            {"units": "1", "long_name": "which invocation of the study computed the case (0: not yet)"},
        ),
    }
    if st.design == "grid":
        data["case_index"] = (
            dims,
            np.arange(len(st.cases)).reshape(shape),
            {"units": "1", "long_name": "case number (order of the cases)"},
        )
    return data


def _success_variable(
    st: Study, dims: tuple[str, ...], status: np.ndarray, metrics: dict[str, np.ndarray], meta: dict[str, Any]
) -> tuple[tuple[str, ...], np.ndarray, dict[str, str]]:
    """The ``success`` variable: 1 where a finished case (ok or stopped) meets every criterion,
    0 where it misses one, NaN where there is no result."""
    n = len(st.cases)
    ok = np.full(n, np.nan)
    for i in range(n):
        if status[i] in ("ok", "stopped"):
            ok[i] = float(all(_meets(metrics[m][i], c) for m, c in meta["success"].items()))
    text = "; ".join(_criterion_text(m, c) for m, c in meta["success"].items())
    return (dims, ok.reshape(st.shape), {"units": "1", "long_name": f"1 if {text}, 0 if not, NaN: no result"})


def _add_time_coords(st: Study, coords: dict[str, Any], meta: dict[str, Any]) -> None:
    """The ``time`` coordinate of the decimated series (and ``xyz`` if a series needs it)."""
    coords["time"] = (
        "time",
        meta["times"],
        {"units": "s", "long_name": f"time (decimated to {st.interval:g} s)"},
    )
    if "xyz" not in coords and any(meta["series"][v]["dims"] == ("xyz",) for v in st.timeseries):
        coords["xyz"] = ("xyz", np.array(["x", "y", "z"]), {"long_name": "Cartesian component"})


def dataset(
    st: Study, records: dict[int, dict[str, Any]], meta: dict[str, Any], attrs: dict[str, Any]
) -> xr.Dataset:
    """The study dataset: cases on the grid dimensions (grid) or the ``case`` dimension."""
    shape, n = st.shape, len(st.cases)
    dims = tuple(p.name for p in st.parameters) if st.design == "grid" else ("case",)
    coords = _parameter_coords(st)
    case, metrics, series = _gather(st, records, meta)
    status = case["status"]
    data = _case_variables(st, dims, case)
    for m in st.metrics:
        data[m] = (dims, metrics[m].reshape(shape), meta["metrics"][m])
    if st.success:
        data["success"] = _success_variable(st, dims, status, metrics, meta)
    for v in st.timeseries:
        extra = meta["series"][v]["dims"]
        data[v] = (
            dims + ("time",) + extra,
            series[v].reshape(shape + meta["series"][v]["shape"]),
            meta["series"][v]["attrs"],
        )
    if st.timeseries:
        _add_time_coords(st, coords, meta)
    ds = xr.Dataset(data, coords=coords)
    counts = {
        s: int(np.sum(status == s)) for s in ("ok", "failed", "stopped", "inaccurate", "error", "pending")
    }
    ds.attrs.update(attrs)
    ds.attrs.update({f"n_{s}": c for s, c in counts.items()})
    ds.attrs["n_cases"] = n
    ds.attrs["complete"] = int(counts["pending"] == 0)
    return ds


def _meets(value: float, c: dict[str, float]) -> bool:
    return bool(
        math.isfinite(value)
        and (c["min"] is None or value >= c["min"])
        and (c["max"] is None or value <= c["max"])
    )


def _criterion_text(metric: str, c: dict[str, Any]) -> str:
    lo = f"{c['min']:g} {c['unit_si']} <= " if c["min"] is not None else ""
    hi = f" <= {c['max']:g} {c['unit_si']}" if c["max"] is not None else ""
    return f"{lo}{metric}{hi} (finite)"


def case_label(ds: xr.Dataset, index: int) -> str:
    """``name=value unit, ...`` of case ``index`` of a study dataset."""
    if ds.attrs["design"] == "grid":
        pos = np.unravel_index(index, ds["status"].shape)
        sel = {str(d): int(k) for d, k in zip(ds["status"].dims, pos, strict=True)}
    else:
        sel = {"case": index}
    out = []
    for p in json.loads(ds.attrs["parameters"]):
        name = p["name"] if f"{p['name']}_vector" not in ds.coords else f"{p['name']}_vector"
        c = ds[name]
        v = c.isel({d: int(sel[d]) for d in c.dims if d in sel}).values
        if v.dtype.kind in "fiu":
            text = f"{float(v):.4g}" if v.ndim == 0 else "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
            out.append(f"{p['name']}={text} {c.attrs.get('units', '1')}")
        else:
            out.append(f"{p['name']}={v}")
    return ", ".join(out)


def summary(ds: xr.Dataset, limit: int = 20) -> str:
    """Counts of ok/failed/stopped/pending cases, this session's rate, and each failure named."""
    a = ds.attrs
    lines = [
        f"study {a['study_name']}: {a['n_cases']} cases: {a['n_ok']} ok, {a['n_failed']} failed, "
        f"{a['n_stopped']} stopped, {a['n_pending']} pending"
        + (f", {a['n_inaccurate']} inaccurate" if a.get("n_inaccurate") else "")
        + (f", {a['n_error']} internal errors" if a.get("n_error") else "")
    ]
    n, wall = int(a["session_cases"]), float(a["session_wall_time"])
    rate = f" ({60 * n / wall:.3g} cases/min)" if n and wall > 0 else ""
    workers = int(a["session_workers"])
    lines.append(
        f"  this run: {n} computed in {wall:.3g} s{rate}, {a['session_executor']} with {workers} "
        f"worker{'s' if workers != 1 else ''}; {a['session_resumed']} done before"
    )
    status = ds["status"].values.reshape(-1)
    message = ds["message"].values.reshape(-1)
    bad = [i for i in range(len(status)) if status[i] in ("failed", "stopped", "inaccurate", "error")]
    for i in bad[:limit]:  # an internal error's message goes on with its traceback: its first line
        lines.append(f"  {status[i]}: case {i} ({case_label(ds, i)}): {str(message[i]).splitlines()[0]}")
    if len(bad) > limit:
        lines.append(f"  ... and {len(bad) - limit} more (see the 'status' and 'message' variables)")
    return "\n".join(lines)
