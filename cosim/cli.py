"""The ``cosim`` command line (docs/architecture.md, "Command-line contract"; the command names are a contract).

User errors print one line ``cosim: error: ...`` on stderr and exit with 2;
no traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from cosim.errors import CosimError
from cosim.master.settings import ALGORITHMS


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


def cmd_run(args: argparse.Namespace) -> int:
    from cosim import api
    from cosim.assembly import plotting, results

    ds = api.run(
        args.scene,
        overrides=_parse_sets(args.set),
        algorithm=args.algorithm,
        step=args.step,
        stop_time=args.stop_time,
        schedule=args.schedule,
    )
    name = ds.attrs["scene_name"]
    out = Path(args.out) if args.out else Path("out") / f"{name}.h5"
    results.write(ds, out)
    png = plotting.plot(ds, out.with_suffix(".png"))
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
    return 1 if ds.attrs["status"] == "failed" else 0


def cmd_schedule(args: argparse.Namespace) -> int:
    from cosim import api
    from cosim.assembly import results
    from cosim.schedule import report as schedule_report

    ds = api.schedule(args.scene, overrides=_parse_sets(args.set), verbose=args.verbose)
    name = ds.attrs["scene_name"]
    out = Path(args.out) if args.out else Path("out") / f"{name}_schedule.h5"
    results.write(ds, out)
    png = schedule_report.plot(ds, out.with_suffix(".png"))
    for line in schedule_report.summary_lines(ds):
        print(line)
    print(f"  dataset             {out}")
    print(f"  plot                {png}")
    print(f"  replay              cosim run {args.scene} --schedule {out}")
    return 0


def cmd_fmus(args: argparse.Namespace) -> int:
    from cosim.assembly import build
    from cosim.config import params
    from cosim.parts import coil as coil_part
    from cosim.parts import finger as finger_part

    def current() -> list[build.BuiltFMU]:
        """The FMUs of the bundled parameter sets, built if missing."""
        coil = params.load("paper_coil", "coil")
        finger = params.load("pneuflex", "finger")
        blocks = [
            coil_part.fmu_block(coil, True),
            coil_part.fmu_block(coil, False),
            finger_part.fmu_block(finger),
        ]
        return [build.build(block, force=args.force) for block in blocks]

    if args.action == "build":
        for built in current():
            print(f"{built.path.name}  (content {built.content_hash[:12]})")
        return 0
    if args.action == "list":
        rows = build.listing()
        if not rows:
            print(f"no FMUs in {build.fmu_dir()} (run 'cosim fmus build')")
        for row in rows:
            print(f"{row['file']:40s} {row['name']:18s} {row['size_kB']:>6s} kB  sha256 {row['sha256']}")
        return 0
    paths = [Path(p) for p in args.paths] or [b.path for b in current()]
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


def cmd_study(args: argparse.Namespace) -> int:
    from cosim.study.runner import plot_success_map, study
    from cosim.study.store import summary

    if args.workers is not None and args.workers < 1:
        raise CosimError(f"--workers expects a positive number, got {args.workers}")
    try:
        ds = study(args.study, out=args.out, workers=args.workers, scheduler=args.scheduler)
    except KeyboardInterrupt:
        print(
            "cosim: interrupted: the finished cases are saved; rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    print(summary(ds))
    out = Path(args.out) if args.out else Path("out") / f"{ds.attrs['study_name']}.h5"
    print(f"  dataset             {out}")
    png = plot_success_map(ds, out.with_suffix(".png"))
    if png:
        print(f"  success map         {png}")
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    from cosim.assembly import results
    from cosim.verification import accuracy, stress

    def log(msg: str) -> None:
        print(msg, flush=True)

    if args.stress:
        rows = stress.run_all(log)
        failed = [c.name for c, o in rows if not o.passed]
        if args.out:
            out = Path(args.out).with_suffix(".md")
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text("# Stress suite\n\n" + stress.markdown(rows) + "\n")
            print(f"  table               {out}")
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
    specs: tuple[accuracy.Spec, ...] = accuracy.DEFAULT_SPECS
    if args.algorithms:
        specs = tuple(accuracy.parse_spec(x.strip()) for x in args.algorithms.split(","))
    if not args.stop_time > 0:
        raise CosimError(f"--stop-time must be positive, got {args.stop_time}")
    ds = accuracy.run_accuracy(
        args.scene,
        stop_time=args.stop_time,
        steps=steps,
        specs=specs,
        overrides=_parse_sets(args.set),
        log=log,
    )
    out = Path(args.out) if args.out else Path("out") / f"accuracy_{ds.attrs['scene_name']}.h5"
    results.write(ds, out)
    png = accuracy.plot(ds, out.with_suffix(".png"))
    md = out.with_suffix(".md")
    md.write_text(f"# Accuracy: scene {ds.attrs['scene_name']}\n\n" + accuracy.markdown(ds) + "\n")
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

    out = Path(args.out) if args.out else Path("out") / "magnetics_compare.h5"
    ds = magnetics_compare.compare()
    results.write(ds, out)
    png = magnetics_compare.plot(ds, out.with_suffix(".png"))
    table = magnetics_compare.markdown_table(ds)
    md = out.with_suffix(".md")
    md.write_text(
        "Relative error of the dipole model, |X_dipole - X_finite| / |X_finite| "
        f"(coil at {magnetics_compare.NOMINAL_CURRENT:g} A; 'overlap': closer than the bodies can be)\n\n"
        + table
    )
    print(table, end="")
    print(
        f"  largest mesh error estimate of the finite forces  {100 * float(ds['force_mesh_error'].max()):.2g} %"
    )
    print(f"  dataset   {out}")
    print(f"  plot      {png}")
    print(f"  table     {md}")
    return 0


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="cosim", description="Co-simulation of magnetic soft hands (FMI 3.0).")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a scene and write its dataset and plot")
    r.add_argument("scene", help="bundled scene name (e.g. guidance) or path to a scene .toml")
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
    s.set_defaults(func=cmd_study)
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
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return int(args.func(args))
    except CosimError as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
