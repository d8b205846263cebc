"""``cosim design SPEC.toml --out DIR``: inverse design end to end (docs/design.md).

:func:`design` loads the spec, searches (:mod:`cosim.design.search`), writes the chosen design as
parameter sets and a scene, verifies it by co-simulation through the study runner
(:mod:`cosim.design.verify`), compares with the paper's design (:mod:`cosim.design.baseline`)
and writes the dataset ``DIR/design.h5`` and the figure ``DIR/design.png``
(:mod:`cosim.design.report`).
"""

from __future__ import annotations

import json
import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from cosim.core import files as core_files
from cosim.design import baseline as bl
from cosim.design import optimise as opt
from cosim.design import report
from cosim.design import search as srch
from cosim.design import verify as ver
from cosim.design.spec import Spec
from cosim.design.spec import load as load_spec
from cosim.errors import OutputError


@dataclass
class Check:
    """One design's co-simulation over its points, beside the criterion's prediction."""

    label: str
    candidate: opt.Candidate | None  # None: the scene's own (paper) design
    points: ver.Points
    predicted: np.ndarray  # (n,) capture margins
    study: xr.Dataset

    stop_time: float = math.inf  # [s] of the verification runs
    hold: bool = False  # a boost-then-hold design: the tip must still touch the target at the stop time
    threshold: float = 0.0  # predicted to close at a margin of at least this (verify.predict_margin)

    @property
    def cosim_success(self) -> np.ndarray:
        """Contact within the stop time with the winding below its class limit, from the run's
        metrics: a run that fails *after* contact still made contact (it is listed in
        :meth:`failures`).  A scheduled design must also still touch at the stop time (final
        gap <= 0), after its boost."""
        ct = self.study["contact_time"].values
        margin = self.study["min_temperature_margin"].values
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(ct) & (ct <= self.stop_time * (1 + 1e-9)) & (margin > 0)
            if self.hold:
                ok &= np.asarray(self.study["final_gap"].values <= 0.0)
            if self.points.masses is not None:  # a lift design: the plate rose off its table
                ok &= np.asarray(self.study["lift"].values == 1)
            return np.asarray(ok)

    def where(self, k: int) -> str:
        """Point ``k``: its target offset, or a lift design's object mass."""
        if self.points.masses is not None:
            return f"object mass {self.points.masses[k] * 1e3:g} g"
        return f"offset {np.round(self.points.offsets[k] * 1e3, 3).tolist()} mm"

    def failures(self) -> list[str]:
        """One line per run that did not end ok (its status and message)."""
        st, msg = self.study["status"].values, self.study["message"].values
        return [
            f"{self.label}: {self.where(k)}: run {st[k]}: {msg[k]}" for k in range(len(st)) if st[k] != "ok"
        ]

    @property
    def predicted_success(self) -> np.ndarray:
        return np.asarray(self.predicted >= self.threshold)

    @property
    def agreement(self) -> float:
        return float(np.mean(self.cosim_success == self.predicted_success))

    def disagreements(self) -> list[str]:
        """One line per point where prediction and co-simulation differ."""
        out = []
        for k in np.flatnonzero(self.cosim_success != self.predicted_success):
            ct = float(self.study["contact_time"].values[k])
            at = "" if self.points.masses is not None else f" at {self.points.pressures[k] / 1e3:g} kPa"
            out.append(
                f"{self.label}: {self.where(int(k))}{at}: predicted margin "
                f"{self.predicted[k]:.3g} ({'closes' if self.predicted[k] >= self.threshold else 'does not close'}), "
                f"co-simulation {'closes' if self.cosim_success[k] else 'does not close'}"
                + (f" (contact at {ct * 1e3:.1f} ms)" if np.isfinite(ct) else " (no contact)")
            )
        return out


def _choose(spec: Spec, coil: opt.Coil) -> tuple[opt.Candidate, list[opt.Candidate], list[opt.Candidate]]:
    """(chosen, front, every candidate); raises the one-line infeasibility error."""
    if spec.pareto is not None:
        front, cands = srch.pareto(spec, coil, spec.pareto, spec.points)
        best = srch.knee(front, spec.pareto) if front else None
    else:
        assert spec.objective is not None
        res = srch.search(spec, coil, spec.objective)
        best, cands, front = res.best, res.candidates, []
    if best is None:
        solved, margin = srch.most_margin(spec, coil)
        opt.raise_infeasible(spec, solved, margin)
        raise AssertionError("unreachable")  # pragma: no cover
    return best, front, cands


def _write_parameter_sets(spec: Spec, c: opt.Candidate, out: Path) -> list[Path]:
    coil_file, magnet_file = out / "design_coil.toml", out / "design_magnet.toml"
    coil_values, coil_sources = _with_kept(
        spec, spec.coil, "coil", ver.coil_values(spec, c), ver.COIL_SOURCES
    )
    coil_file.write_text(
        ver.parameter_set_text(
            f"Coil designed by cosim design ({spec.name}): {ver.describe(c)}.", coil_values, coil_sources
        )
    )
    mag_values, mag_sources = _with_kept(
        spec, spec.magnet, "permanent_magnet", ver.magnet_values(c), ver.magnet_sources(c)
    )
    magnet_file.write_text(
        ver.parameter_set_text(
            f"Magnet designed by cosim design ({spec.name}): {c.grade.name}.", mag_values, mag_sources
        )
    )
    return [coil_file, magnet_file]


def _with_kept(
    spec: Spec,
    part: str,
    kind: str,
    values: dict[str, tuple[float, str]],
    sources: dict[str, str],
) -> tuple[dict[str, tuple[float, str]], dict[str, str]]:
    """The designed values plus every other value of the part's parameter schema, kept from the
    scene part's own parameter set (with its source), so the file loads as a parameter set."""
    from cosim.config import params as params_mod
    from cosim.parts import PARAMETER_SCHEMAS

    raw = spec.scene.parts[part]
    pset = params_mod.load(raw["parameters"], kind, spec.scene.source, f"parts.{part}.parameters")
    values, sources = dict(values), dict(sources)
    for name, fld in PARAMETER_SCHEMAS[kind].items():
        if name not in values:
            values[name] = (pset.values[name], fld.unit)
            sources[name] = f"kept from parameter set '{raw['parameters']}': {pset.sources[name]}"
    return values, sources


OUTPUTS = ("design.h5", "design.png", "design_coil.toml", "design_magnet.toml", "design_scene.toml")
"""The files a design writes into its output directory (and the verification runs' own)."""


def check_out_dir(out_dir: Path) -> Path:
    """``out_dir``, created, if it can be the design's output directory: absent or a directory (a
    symlink counts as its target) this process may write into, with none of :data:`OUTPUTS` a
    directory, device or FIFO.  Raises :class:`~cosim.errors.OutputError` (one line), before any work."""
    what = "design output directory"
    try:
        st = os.stat(out_dir)  # follows symlinks: the kind of the target is what counts
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise core_files.io_error(out_dir, what, exc) from None
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise OutputError(
            f"{out_dir}: is {core_files.kind(st.st_mode)}; the {what} must be a directory (or a new path)"
        )
    for name in OUTPUTS:  # the nearest existing ancestor is a writable directory; no output is a FIFO, ...
        core_files.check_output(out_dir / name, f"design file {name}")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise core_files.io_error(out_dir, what, exc) from None
    return out_dir


def design(
    spec_path: str | Path,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: Any = None,
    baseline: bool | None = None,
) -> xr.Dataset:
    """Run the design study of ``spec_path`` into ``out`` (default ``out/NAME``); its dataset.

    ``workers``/``scheduler``: as :func:`cosim.study` (the verification studies); ``baseline``
    overrides the spec's ``verify.baseline``."""
    spec = load_spec(spec_path)
    out_dir = check_out_dir(Path(out) if out is not None else Path("out") / spec.name)
    coil = opt.coil_constants(spec)
    chosen, front, cands = _choose(spec, coil)
    files = _write_parameter_sets(spec, chosen, out_dir)
    workers = workers or spec.verify["workers"]
    points = ver.verification_points(spec)
    checks = [
        Check(
            "design",
            chosen,
            points,
            ver.predicted_margins(spec, chosen, points),
            ver.cosimulate(spec, chosen, points, out_dir, "design", workers, scheduler),
            ver.stop_time(spec),
            chosen.hold_current is not None,
            spec.verify["predict_margin"],
        )
    ]
    files.append(out_dir / "design_scene.toml")
    base = None
    if (spec.verify["baseline"] if baseline is None else baseline) and spec.kind == "capture":
        base = bl.baseline(spec, coil)
        checks += _baseline_checks(spec, base, out_dir, workers, scheduler)
    ds = report.dataset(spec, chosen, front, cands, checks, base)
    ds.attrs["files"] = json.dumps([str(f) for f in files])
    report.write(ds, out_dir / "design.h5")
    report.plot(ds, out_dir / "design.png")
    return ds


def _baseline_checks(
    spec: Spec, b: bl.Baseline, out_dir: Path, workers: int | None, scheduler: Any
) -> list[Check]:
    p0 = spec.pressures[0]
    checks = []
    runs: list[tuple[str, opt.Candidate | None, np.ndarray]] = [
        ("paper", None, bl.corners(b.center, b.paper_halfwidth))
    ]
    if b.designed is not None:
        runs.append(("equal_mass", b.designed, bl.corners(b.center, b.designed_halfwidth)))
    if b.lightest is not None:
        runs.append(("lightest", b.lightest, b.center[None, :]))
    for label, cand, offsets in runs:
        pts = ver.Points(offsets, np.full(len(offsets), p0))
        sp = (
            spec
            if cand is None
            else bl.spec_for(spec, b, "designed" if label == "equal_mass" else "lightest")
        )
        checks.append(
            Check(
                label,
                cand,
                pts,
                ver.predicted_margins(sp, cand, pts),
                ver.cosimulate(sp, cand, pts, out_dir, label, workers, scheduler),
                ver.stop_time(spec),
                cand is not None and cand.hold_current is not None,
                spec.verify["predict_margin"],
            )
        )
    return checks
