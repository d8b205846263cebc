"""Snapshot every bundled scene's dataset, and compare two snapshots bit for bit.

A refactoring must not change a number.  This script runs every bundled scene
(``models/scenes/*.toml``) through the public front door :func:`cosim.run`, and the
scheduling problem of every scene that has a ``[schedule]`` table through
:func:`cosim.api.schedule`, and writes the numeric variables and coordinates of each
dataset to ``DIR/NAME.nc``.  Run it before and after a change on the same machine
(the bundled scenes are deterministic), then compare::

    .venv/bin/python benchmarks/scene_snapshot.py write /tmp/before      # on the old tree
    .venv/bin/python benchmarks/scene_snapshot.py write /tmp/after       # on the new tree
    .venv/bin/python benchmarks/scene_snapshot.py compare /tmp/before /tmp/after

``compare`` exits 1 when any numeric variable differs in shape, dtype or a single bit
(NaN compares equal to NaN), or when a snapshot has a dataset or variable the other
lacks; it prints one line per dataset.  Only the numbers are compared: attributes carry
wall times and versions that differ between any two runs.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

import cosim
from cosim import api

SCENES = Path(__file__).resolve().parents[1] / "models" / "scenes"


def _numeric(ds: xr.Dataset) -> xr.Dataset:
    """The dataset's numeric variables and coordinates, without attributes."""
    keep = {
        name: (var.dims, var.values)
        for name, var in ds.variables.items()
        if np.issubdtype(var.dtype, np.number) or var.dtype == bool
    }
    out = xr.Dataset()
    for name, (dims, values) in keep.items():
        out[f"v__{name}"] = (tuple(f"{name}__{d}" for d in dims), values)
    return out


def write(directory: Path, only: list[str]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for path in sorted(SCENES.glob("*.toml")):
        name = path.stem
        if only and name not in only:
            continue
        t0 = time.perf_counter()
        ds = cosim.run(name)
        _numeric(ds).to_netcdf(directory / f"{name}.nc", engine="h5netcdf")
        print(f"{name}: {time.perf_counter() - t0:.1f} s, status {ds.attrs.get('status', '-')}", flush=True)
        if "[schedule]" in path.read_text():
            t0 = time.perf_counter()
            sd = api.schedule(name)
            _numeric(sd).to_netcdf(directory / f"{name}__schedule.nc", engine="h5netcdf")
            print(f"{name} schedule: {time.perf_counter() - t0:.1f} s", flush=True)


def compare(a: Path, b: Path) -> int:
    names_a = {p.name for p in a.glob("*.nc")}
    names_b = {p.name for p in b.glob("*.nc")}
    bad = 0
    for name in sorted(names_a | names_b):
        if name not in names_a or name not in names_b:
            print(f"{name}: only in {a if name in names_a else b}")
            bad += 1
            continue
        with (
            xr.open_dataset(a / name, engine="h5netcdf") as da,
            xr.open_dataset(b / name, engine="h5netcdf") as db,
        ):
            diffs = []
            for var in sorted(set(da.variables) | set(db.variables)):
                if var not in da.variables or var not in db.variables:
                    diffs.append(f"{var} missing on one side")
                    continue
                x, y = da[var].values, db[var].values
                if x.shape != y.shape or x.dtype != y.dtype:
                    diffs.append(f"{var} {x.dtype}{x.shape} vs {y.dtype}{y.shape}")
                elif not np.array_equal(x, y, equal_nan=np.issubdtype(x.dtype, np.floating)):
                    diffs.append(f"{var} differs")
            n = len(da.variables)
        if diffs:
            bad += 1
            print(f"{name}: {len(diffs)} of {n} variables differ: {', '.join(diffs[:8])}")
        else:
            print(f"{name}: {n} variables identical")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    w = sub.add_parser("write", help="run every bundled scene and write DIR/NAME.nc")
    w.add_argument("directory", type=Path)
    w.add_argument("--only", nargs="*", default=[], help="scene names (default: all)")
    c = sub.add_parser("compare", help="compare two snapshot directories bit for bit")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    if args.command == "write":
        write(args.directory, args.only)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
