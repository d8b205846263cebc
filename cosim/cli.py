"""The ``cosim`` command line (docs/architecture.md, "Command-line contract"; the command names are a contract).

User errors print one line ``cosim: error: ...`` on stderr and exit with 2 (bad input) or 3
(I/O); an internal error prints one line with the path of a log holding its traceback and exits
with 70 (docs/reliability.md).  No traceback on the terminal.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from cosim.core.files import atomic_write_text
from cosim.errors import CosimError, CosimIOError
from cosim.master.settings import ALGORITHMS

EXIT_INPUT = 2  # CosimError: bad input the user can fix
EXIT_IO = 3  # CosimIOError or OSError: a file-system problem
EXIT_INTERNAL = 70  # anything else: a bug (EX_SOFTWARE); the traceback goes to a log file


def _parse_sets(items: list[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        if "=" not in item:
            raise CosimError(f"--set expects key=value, got '{item}'")
        key, value = item.split("=", 1)
        out[key.strip()] = value.strip()
    return out


def _fmt(x: float, unit: str, scale: float = 1.0, digits: int = 4) -> str:
    if not math.isfinite(x):
        return "none"
    return f"{x * scale:.{digits}g} {unit}"


def _output(out: str | Path, *siblings: str) -> Path:
    """An output path and its sibling files (``.png``, ``.md``), checked before anything is computed:
    each a regular file or a new one in a writable directory (else one line, exit 3)."""
    from cosim.core import files
    from cosim.errors import OutputError

    path = files.check_output(out, "dataset")
    for suffix in siblings:
        if path.suffix == suffix:
            raise OutputError(f"{out}: the dataset and its {suffix} file would be the same file; use .h5")
        files.check_output(path.with_suffix(suffix), f"{suffix[1:]} file")
    return path


def _default_out(name: str, suffix: str = ".h5") -> Path:
    """``out/NAME.h5`` for a name from data (a scene's): one safe file name, never a path."""
    from cosim.core.files import safe_name

    return Path("out") / f"{safe_name(name)}{suffix}"


def _plot(draw: Callable[[Any, Path], Path | None], ds: Any, path: Path) -> Path | None:
    """``draw(ds, tmp)`` into a temporary file renamed over ``path`` (atomic, like the dataset)."""
    from cosim.core import files

    with files.atomic_path(path, "plot") as tmp:
        made = draw(ds, tmp)
    return path if made is not None else None


def cmd_run(args: argparse.Namespace) -> int:
    from cosim import api
    from cosim.assembly import plotting, results

    checked = _output(args.out, ".png") if args.out else None
    ds = api.run(
        args.scene,
        overrides=_parse_sets(args.set),
        algorithm=args.algorithm,
        step=args.step,
        stop_time=args.stop_time,
        schedule=args.schedule,
        accept_inaccurate=args.accept_inaccurate,
        allow_large=args.allow_large,
    )
    name = ds.attrs["scene_name"]
    out = checked or _output(_default_out(name), ".png")
    results.write(ds, out)
    png = _plot(plotting.plot, ds, out.with_suffix(".png"))
    print(
        f"scene {name}: {ds.attrs['status']}" + (f" ({ds.attrs['message']})" if ds.attrs["message"] else "")
    )
    if "contact_time" in ds:
        print(f"  time to contact     {_fmt(float(ds['contact_time']), 'ms', 1e3)}")
        print(f"  final gap           {_fmt(float(ds['final_gap']), 'mm', 1e3)}")
        print(f"  peak coil temp.     {_fmt(float(ds['peak_coil_temperature']) - 273.15, 'degC')}")
        print(f"  min. temp. margin   {_fmt(float(ds['min_temperature_margin']), 'K')}")
    if ds.attrs.get("claim"):
        print(f"  paper's claim       {ds.attrs['claim']}")
    for line in str(ds.attrs.get("outcome", "")).splitlines():
        print(f"  outcome             {line}")
    if "wall_time" in ds.attrs:
        print(f"  wall time           {ds.attrs['wall_time']:.3g} s")
        steps = ds.attrs["macro_steps"]
        if ds.attrs.get("adaptive"):
            print(
                f"  macro steps         {steps} adaptive, at most {ds.attrs['macro_step'] * 1e3:g} ms "
                f"({ds.attrs['algorithm']}, {ds.attrs['rejected_steps']} rejected, "
                f"tolerance {ds.attrs['tolerance']:g} {ds.attrs['tolerance_control']})"
            )
        else:
            print(
                f"  macro steps         {steps} x {ds.attrs['macro_step'] * 1e3:g} ms ({ds.attrs['algorithm']})"
            )
        if "passes" in ds.attrs:
            print(
                f"  global error        estimated {ds.attrs['global_error_estimate']:.3g} after "
                f"{ds.attrs['passes']} passes at local tolerances {ds.attrs['pass_tolerances']}"
            )
    print(f"  dataset             {out}")
    if png:
        print(f"  plot                {png}")
    if "schedule_verification" in ds.attrs:
        from cosim.schedule.replay import report_lines

        for line in report_lines(ds):
            print(line)
        if not ds.attrs["schedule_ok"]:
            return 1
    if ds.attrs["status"] == "inaccurate" and not args.accept_inaccurate:
        print(
            f"cosim: error: scene {name}: the result is inaccurate (see above; --accept-inaccurate keeps it)",
            file=sys.stderr,
        )
        return 1
    return 1 if ds.attrs["status"] == "failed" else 0


def cmd_schedule(args: argparse.Namespace) -> int:
    from cosim import api
    from cosim.assembly import results
    from cosim.schedule import report as schedule_report

    checked = _output(args.out, ".png") if args.out else None
    ds = api.schedule(args.scene, overrides=_parse_sets(args.set), verbose=args.verbose)
    name = ds.attrs["scene_name"]
    out = checked or _output(_default_out(f"{name}_schedule"), ".png")
    results.write(ds, out)
    png = _plot(schedule_report.plot, ds, out.with_suffix(".png"))
    for line in schedule_report.summary_lines(ds):
        print(line)
    print(f"  dataset             {out}")
    print(f"  plot                {png}")
    print(f"  replay              cosim run {args.scene} --schedule {out}")
    if not ds.attrs.get("solver_certified", 1) and not args.accept_uncertified:
        print(
            f"cosim: error: IPOPT did not certify the optimum ({ds.attrs['solver_status']}): the schedule is "
            "feasible but maybe not optimal (--accept-uncertified keeps it; docs/scheduling.md)",
            file=sys.stderr,
        )
        return 1
    return 0


def cmd_fmus(args: argparse.Namespace) -> int:
    from cosim.assembly import build
    from cosim.config import params
    from cosim.parts import coil as coil_part
    from cosim.parts import finger as finger_part
    from cosim.parts import held_object as object_part

    def blocks() -> list[Any]:
        coil = params.load("paper_coil", "coil")
        finger = params.load("pneuflex", "finger")
        return [
            coil_part.fmu_block(coil, True),
            coil_part.fmu_block(coil, False),
            finger_part.fmu_block(finger),
            object_part.fmu_block(params.load("foam_ball", "held_object")),
        ]

    def current() -> list[build.BuiltFMU]:
        """The FMUs of the bundled parameter sets, built if missing or failing their SHA-256 check."""
        return [build.build(block, force=args.force) for block in blocks()]

    if args.action == "build":
        for built in current():
            note = f"; {built.note}" if built.note else ""
            print(f"{built.path.name}  (content {built.content_hash[:12]}{note})")
        return 0
    if args.action == "list":
        rows = build.listing()
        if not rows:
            print(f"no FMUs in {build.fmu_dir()} (run 'cosim fmus build')")
        for row in rows:
            print(
                f"{row['file']:40s} {row['name']:18s} {row['size_kB']:>6s} kB  sha256 {row['sha256']}"
                + ("" if row["status"] == "ok" else f"  FAILS CHECK: {row['status']}")
            )
        return 1 if any(row["status"] != "ok" for row in rows) else 0
    # validate what is cached (a damaged entry is reported, not silently rebuilt); build what is missing
    paths = [Path(p) for p in args.paths] or [
        build.cached(b) if build.cached(b).exists() else build.build(b).path for b in blocks()
    ]
    bad = 0
    for path in paths:
        if not path.exists():
            raise CosimError(f"{path}: FMU not found")
        problems = build.validate(path)
        print(f"{path.name}: {'valid' if not problems else f'{len(problems)} problem(s)'}")
        for p in problems:
            print(f"  - {p.splitlines()[0]}")
        bad += bool(problems)
    return 1 if bad else 0


def _check_workers(workers: int | None, oversubscribe: bool) -> None:
    """``--workers``: positive, and at most one per CPU unless ``--oversubscribe``."""
    from cosim.core.limits import cpu_count

    if workers is None:
        return
    if workers < 1:
        raise CosimError(f"--workers expects a positive number, got {workers}")
    if workers > cpu_count() and not oversubscribe:
        raise CosimError(
            f"--workers {workers} is more than the {cpu_count()} CPUs of this machine "
            "(each worker is CPU-bound; --oversubscribe to run them anyway)"
        )


_SCHEDULER = re.compile(r"(tcp|tls|inproc|ucx|ws|wss)://[A-Za-z0-9_.\-\[\]:]+(:\d{1,5})?/?")


def _check_scheduler(address: str | None) -> None:
    """``--scheduler``: ``local`` or a Dask address ``PROTOCOL://HOST:PORT``."""
    if address is not None and address != "local" and not _SCHEDULER.fullmatch(address):
        raise CosimError(
            f"--scheduler expects 'local' or a Dask scheduler address such as tcp://host:8786, got '{address}'"
        )


def cmd_study(args: argparse.Namespace) -> int:
    from cosim.study.plot import plot_success_map
    from cosim.study.runner import study
    from cosim.study.store import summary

    _check_workers(args.workers, args.oversubscribe)
    _check_scheduler(args.scheduler)
    checked = _output(args.out, ".png") if args.out else None
    try:
        ds = study(
            args.study,
            out=checked,
            workers=args.workers,
            scheduler=args.scheduler,
            allow_large=args.allow_large,
        )
    except KeyboardInterrupt:
        print(
            "cosim: interrupted: the finished cases are saved; rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    print(summary(ds))
    out = checked or _default_out(ds.attrs["study_name"])
    print(f"  dataset             {out}")
    png = _plot(plot_success_map, ds, out.with_suffix(".png"))
    if png:
        print(f"  success map         {png}")
    if ds.attrs.get("n_error"):
        print(
            f"cosim: internal error: {ds.attrs['n_error']} case(s) hit an internal error (status 'error'; "
            f"tracebacks in the 'message' variable of {out}; please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    return 0


def cmd_design(args: argparse.Namespace) -> int:
    """``cosim design SPEC --out DIR``: inverse design (docs/design.md)."""
    import json

    from cosim.design.run import design

    _check_workers(args.workers, False)
    _check_scheduler(args.scheduler)
    ds = design(
        args.spec,
        out=args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        baseline=False if args.no_baseline else None,
    )
    print("\n".join(json.loads(ds.attrs["summary"])))
    for line in json.loads(ds.attrs["disagreements"]):
        print(f"  disagreement: {line}")
    for line in json.loads(ds.attrs["failures"]):
        print(f"  run not ok: {line}")
    print(f"  verified            {'yes' if ds.attrs['verified'] else 'NO'}")
    for f in json.loads(ds.attrs["files"]):
        print(f"  wrote               {f}")
    return 0 if ds.attrs["verified"] else 1


def cmd_accuracy(args: argparse.Namespace) -> int:
    from cosim.assembly import results
    from cosim.verification import accuracy, stress

    def log(msg: str) -> None:
        print(msg, flush=True)

    if args.stress:
        table = _output(Path(args.out).with_suffix(".md")) if args.out else None
        rows = stress.run_all(log)
        failed = [c.name for c, o in rows if not o.passed]
        if table:
            atomic_write_text(table, "# Stress suite\n\n" + stress.markdown(rows) + "\n", "table")
            print(f"  table               {table}")
        print(
            f"stress suite: {len(rows) - len(failed)} of {len(rows)} cases as expected"
            + (f"; failed: {', '.join(failed)}" if failed else "")
        )
        return 1 if failed else 0
    if not args.scene:
        raise CosimError("accuracy: give a SCENE (or --stress)")
    steps = None
    if args.steps:
        try:
            steps = tuple(float(x) for x in args.steps.split(","))
        except ValueError:
            raise CosimError(
                f"--steps expects comma-separated macro steps in s, got '{args.steps}'"
            ) from None
        bad = [x for x in steps if not (math.isfinite(x) and x > 0)]
        if bad or len(steps) > 12:
            raise CosimError(f"--steps expects 1 to 12 positive finite macro steps in s, got '{args.steps}'")
    specs: tuple[accuracy.Spec, ...] = accuracy.DEFAULT_SPECS
    if args.algorithms:
        specs = tuple(accuracy.parse_spec(x.strip()) for x in args.algorithms.split(","))
    if not (math.isfinite(args.stop_time) and args.stop_time > 0):
        raise CosimError(f"--stop-time must be a positive finite number of seconds, got {args.stop_time}")
    if steps:
        from cosim.core import limits

        limits.check_steps(args.stop_time / min(steps), False, "accuracy run at the smallest --steps")
    checked = _output(args.out, ".png", ".md") if args.out else None
    ds = accuracy.run_accuracy(
        args.scene,
        stop_time=args.stop_time,
        steps=steps,
        specs=specs,
        overrides=_parse_sets(args.set),
        log=log,
    )
    out = checked or _output(_default_out(f"accuracy_{ds.attrs['scene_name']}"), ".png", ".md")
    results.write(ds, out)
    png = _plot(accuracy.plot, ds, out.with_suffix(".png"))
    md = out.with_suffix(".md")
    text = f"# Accuracy: scene {ds.attrs['scene_name']}\n\n" + accuracy.markdown(ds) + "\n"
    atomic_write_text(md, text, "table")
    print(accuracy.orders_text(ds))
    print(
        f"  reference error     {float(ds['reference_error']):.2e} (rtol {ds.attrs['reference_rtol_loose']:g} vs {ds.attrs['reference_rtol']:g})"
    )
    print(f"  dataset             {out}")
    print(f"  work-precision plot {png}")
    print(f"  table               {md}")
    return 0


def cmd_magnetics(args: argparse.Namespace) -> int:
    """``cosim magnetics compare``: dipole vs finite-size forces and torques (docs/magnetics.md)."""
    from cosim.analysis import magnetics_compare
    from cosim.assembly import results

    out = _output(args.out or Path("out") / "magnetics_compare.h5", ".png", ".md")
    ds = magnetics_compare.compare()
    results.write(ds, out)
    png = _plot(magnetics_compare.plot, ds, out.with_suffix(".png"))
    table = magnetics_compare.markdown_table(ds)
    md = out.with_suffix(".md")
    atomic_write_text(
        md,
        "Relative error of the dipole model, |X_dipole - X_finite| / |X_finite| "
        f"(coil at {magnetics_compare.NOMINAL_CURRENT:g} A; 'overlap': closer than the bodies can be)\n\n"
        + table,
        "table",
    )
    print(table, end="")
    print(
        f"  largest mesh error estimate of the finite forces  {100 * float(ds['force_mesh_error'].max()):.2g} %"
    )
    print(f"  dataset   {out}")
    print(f"  plot      {png}")
    print(f"  table     {md}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from cosim.export import ssp

    out = Path(args.out)
    path = ssp.export_ssp(
        args.scene,
        out,
        fmi=args.fmi,
        overrides=_parse_sets(args.set),
        stop_time=args.stop_time,
        step=args.step,
        target=args.target,
    )
    what = ", connections as deviations from the initial values" if args.target == "fmpy" else ""
    print(f"{path}  (SSP 1.0, FMI {args.fmi}.0 co-simulation FMUs{what}; run it back: cosim run {path})")
    return 0


def cmd_grasp(args: argparse.Namespace) -> int:
    """``cosim grasp SCENE``: the largest force pulse a held object's grasp survives (docs/hand.md)."""
    from cosim.analysis import grasp

    base = _parse_sets(args.set)
    cases = [("as set", base)]
    if args.compare:
        cases.append((" ".join(args.compare), {**base, **_parse_sets(args.compare)}))
    found = []
    for label, overrides in cases:
        search = grasp.largest_pulse(args.scene, overrides, start=args.start, resolution=args.resolution)
        found.append(search)
        lost = "none up to the last doubling" if search.lost == float("inf") else f"{search.lost:.4g} N"
        print(f"grasp {args.scene} ({label}): survives {search.survived:.4g} N, lost at {lost} ", end="")
        print(f"({len(search.runs)} runs, resolution {search.resolution:g} N)")
        if not search.held_without_pulse:
            print("  not held even without a pulse")
        for amplitude, ok, displacement in search.runs:
            verdict = "held" if ok else "lost"
            print(f"  {amplitude:8.4g} N  {verdict}  final displacement {1e3 * displacement:.3g} mm")
    if len(found) == 2 and found[1].survived > 0:
        change = found[0].survived / found[1].survived - 1.0
        print(f"  change against '{cases[1][0]}': {100 * change:+.0f} %")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line error contract: ``cosim: error: ...`` and exit 2, no usage block."""

    def error(self, message: str) -> NoReturn:
        print(f"cosim: error: {_one_line(message)} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(EXIT_INPUT)


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cosim", description="Co-simulation of magnetic soft hands (FMI 3.0).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene and write its dataset and plot")
    r.add_argument(
        "scene", help="bundled scene name (e.g. guidance), path to a scene .toml or an exported FILE.ssp"
    )
    r.add_argument("--out", help="dataset path (.h5); the plot goes next to it (default out/SCENE.h5)")
    r.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key, e.g. parts.coil.voltage='12 V' or parts.coil.params.R_th='20 K/W'",
    )
    r.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        help="co-simulation algorithm (docs/numerics.md); extrapolation, adaptive step etc.: --set master.KEY=VALUE",
    )
    r.add_argument("--step", type=float, help="macro step [s]")
    r.add_argument("--stop-time", type=float, help="stop time [s]")
    r.add_argument(
        "--schedule",
        metavar="FILE",
        help="replay a schedule from 'cosim schedule' (the coil voltage follows it) and verify it",
    )
    r.add_argument(
        "--accept-inaccurate",
        action="store_true",
        help="run a macro step beyond the coupled time scales and exit 0 when the coupling error estimate "
        "exceeds master.accuracy (status 'inaccurate'; docs/reliability.md)",
    )
    r.add_argument(
        "--allow-large",
        action="store_true",
        help="run more than 1e6 macro steps (the limit and the cost estimate: docs/reliability.md)",
    )
    r.set_defaults(func=cmd_run)
    sch = sub.add_parser(
        "schedule", help="optimal coil-voltage schedule under thermal limits (docs/scheduling.md)"
    )
    sch.add_argument("scene", help="scene with a [schedule] table, e.g. guidance_soft_landing or long_hold")
    sch.add_argument(
        "--out", help="schedule dataset (.h5); the plot goes next to it (default out/SCENE_schedule.h5)"
    )
    sch.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    sch.add_argument("--verbose", action="store_true", help="print IPOPT's iterations")
    sch.add_argument(
        "--accept-uncertified",
        action="store_true",
        help="exit 0 with a feasible schedule whose optimality IPOPT did not certify",
    )
    sch.set_defaults(func=cmd_schedule)
    f = sub.add_parser("fmus", help="build, list or validate the FMUs")
    f.add_argument("action", choices=("build", "list", "validate"))
    f.add_argument("paths", nargs="*", help="FMUs to validate (default: the current FMUs, built if missing)")
    f.add_argument("--force", action="store_true", help="rebuild even if cached")
    f.set_defaults(func=cmd_fmus)
    s = sub.add_parser("study", help="run a parameter study (resumable) into one HDF5 file")
    s.add_argument("study", help="study .toml file (see docs/studies.md)")
    s.add_argument("--out", help="study dataset (.h5), rerun to resume (default out/NAME.h5)")
    s.add_argument("--workers", type=int, help="worker processes (default: one per CPU; 1: in this process)")
    s.add_argument(
        "--scheduler",
        metavar="ADDRESS|local",
        help="run on Dask distributed: a scheduler address (tcp://host:8786) or 'local' (a LocalCluster)",
    )
    s.add_argument(
        "--allow-large",
        action="store_true",
        help="run a study of more than 10000 cases (the limit and the cost estimate: docs/reliability.md)",
    )
    s.add_argument("--oversubscribe", action="store_true", help="allow --workers beyond the CPU count")
    s.set_defaults(func=cmd_study)
    d = sub.add_parser(
        "design", help="inverse design: magnet, coil and current for a region (docs/design.md)"
    )
    d.add_argument("spec", help="design spec .toml file (see docs/design.md)")
    d.add_argument("--out", help="output directory (default out/NAME)")
    d.add_argument("--workers", type=int, help="verification worker processes (default: one per CPU)")
    d.add_argument("--scheduler", metavar="ADDRESS|local", help="verify on Dask distributed (as cosim study)")
    d.add_argument("--no-baseline", action="store_true", help="skip the comparison with the paper's design")
    d.set_defaults(func=cmd_design)
    acc = sub.add_parser(
        "accuracy", help="coupling error against run time for every algorithm; --stress: the stress suite"
    )
    acc.add_argument("scene", nargs="?", help="bundled scene name or path to a scene .toml")
    acc.add_argument("--out", help="dataset path (.h5); the PNG and the markdown table go next to it")
    acc.add_argument("--stop-time", type=float, default=0.15, help="stop time [s] (default 0.15)")
    acc.add_argument(
        "--steps",
        help="macro steps [s], comma-separated, the largest over powers of two (default 2h, h, h/2)",
    )
    acc.add_argument(
        "--algorithms",
        help="comma-separated ALGORITHM[:xK][:adaptive|:global] (global: adaptive with global tolerance "
        "control), e.g. jacobi:x0,newton:x1,gauss-seidel:x1:global",
    )
    acc.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    acc.add_argument("--stress", action="store_true", help="run the stress suite instead (docs/numerics.md)")
    acc.set_defaults(func=cmd_accuracy)
    g = sub.add_parser("magnetics", help="dipole vs exact finite-size magnetics (magpylib)")
    g.add_argument("action", choices=("compare",))
    g.add_argument(
        "--out",
        help="dataset path (.h5); plot (.png) and table (.md) go next to it (default out/magnetics_compare.h5)",
    )
    g.set_defaults(func=cmd_magnetics)
    ex = sub.add_parser(
        "export", help="export a scene as an SSP 1.0 archive of co-simulation FMUs (docs/export.md)"
    )
    ex.add_argument("scene", help="bundled scene name or path to a scene .toml")
    ex.add_argument("--out", required=True, help="the archive to write (FILE.ssp)")
    ex.add_argument(
        "--fmi", choices=("2", "3"), default="2", help="FMI version of the FMUs inside (default 2)"
    )
    ex.add_argument(
        "--target",
        choices=("any", "fmpy"),
        default="any",
        help="fmpy: connections carry deviations from the initial values, for FMPy's simulate_ssp (default any)",
    )
    ex.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    ex.add_argument(
        "--step", type=float, help="macro step of the default experiment [s] (default: the scene's)"
    )
    ex.add_argument(
        "--stop-time", type=float, help="stop time of the default experiment [s] (default: the scene's)"
    )
    ex.set_defaults(func=cmd_export)
    gr = sub.add_parser(
        "grasp", help="largest force pulse a held object's grasp survives, by bisection (docs/hand.md)"
    )
    gr.add_argument("scene", help="a scene with a held_object part (e.g. hand_stabilisation)")
    gr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene key")
    gr.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="search again with these overrides too (e.g. parts.palm_magnet.params.remanence=0T) and compare",
    )
    gr.add_argument(
        "--start", type=float, default=1.0, help="first upper guess of the amplitude [N] (default 1)"
    )
    gr.add_argument(
        "--resolution", type=float, default=0.05, help="bracket width to stop at [N] (default 0.05)"
    )
    gr.set_defaults(func=cmd_grasp)
    return p


def _one_line(text: object) -> str:
    """A message as one line (an exception text with newlines would break the contract)."""
    return " ".join(str(text).split()) or "(no message)"


def _internal_error_log(exc: BaseException) -> Path | None:
    """Write the traceback of an internal error to a log file; its path, or None if none can be written."""
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    name = f"cosim-internal-{stamp}-{os.getpid()}.log"
    text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    dirs = [Path(os.environ["COSIM_LOG_DIR"])] if os.environ.get("COSIM_LOG_DIR") else []
    dirs += [Path("out") / "log", Path(tempfile.gettempdir())]
    for directory in dirs:
        try:
            directory.mkdir(parents=True, exist_ok=True)
            path = directory / name
            path.write_text(f"cosim {' '.join(sys.argv[1:])}\n{text}")
            return path
        except OSError:
            continue
    return None


def _run_command(args: argparse.Namespace) -> int:
    """Run a parsed command; every exception class becomes one line and an exit code (docs/reliability.md)."""
    try:
        return int(args.func(args))
    except CosimIOError as exc:
        print(f"cosim: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_IO
    except CosimError as exc:
        print(f"cosim: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as exc:
        # a size limit the checks missed: still one line, but also a bug to report
        log = _internal_error_log(exc)
        print(
            f"cosim: internal error: {type(exc).__name__}: the input is too large (traceback in {log})",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"cosim: error: {where}{_one_line(exc.strerror or exc)}", file=sys.stderr)
        return EXIT_IO
    except Exception as exc:  # noqa: BLE001 - the last resort: one line, the traceback in a log
        log = _internal_error_log(exc)
        where = f"traceback in {log}" if log else "no log file could be written"
        print(
            f"cosim: internal error: {type(exc).__name__}: {_one_line(exc)} ({where}; please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def main(argv: list[str] | None = None) -> int:
    """The ``cosim`` command: exit 0 ok, 1 a result that fails its check, 2 bad input, 3 I/O, 70 internal."""
    try:
        args = parser().parse_args(argv)
    except SystemExit as exc:  # argparse: usage line + one error line, exit 2 (or 0 for --help)
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_INPUT
    return _run_command(args)


if __name__ == "__main__":
    sys.exit(main())
