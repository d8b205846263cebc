"""The ``cosim`` command line (DESIGN §7; the command names are a contract).

User errors print one line ``cosim: error: ...`` on stderr and exit with 2;
no traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from .errors import CosimError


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
    from . import api, plotting, results

    ds = api.run(
        args.scene,
        overrides=_parse_sets(args.set),
        algorithm=args.algorithm,
        step=args.step,
        stop_time=args.stop_time,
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
        print(
            f"  macro steps         {steps} x {ds.attrs['macro_step'] * 1e3:g} ms ({ds.attrs['algorithm']})"
        )
    print(f"  dataset             {out}")
    if png:
        print(f"  plot                {png}")
    return 1 if ds.attrs["status"] == "failed" else 0


def cmd_fmus(args: argparse.Namespace) -> int:
    from . import build, params, scenario

    def current() -> list[build.BuiltFMU]:
        """The FMUs of the bundled parameter sets, built if missing."""
        coil = params.load("paper_coil", "coil")
        finger = params.load("pneuflex", "finger")
        blocks = [
            scenario.coil_fmu_block(coil, True),
            scenario.coil_fmu_block(coil, False),
            scenario.finger_fmu_block(finger),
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
    r.add_argument("--algorithm", choices=("jacobi", "gauss-seidel"))
    r.add_argument("--step", type=float, help="macro step [s]")
    r.add_argument("--stop-time", type=float, help="stop time [s]")
    r.set_defaults(func=cmd_run)
    f = sub.add_parser("fmus", help="build, list or validate the FMUs")
    f.add_argument("action", choices=("build", "list", "validate"))
    f.add_argument("paths", nargs="*", help="FMUs to validate (default: the current FMUs, built if missing)")
    f.add_argument("--force", action="store_true", help="rebuild even if cached")
    f.set_defaults(func=cmd_fmus)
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
