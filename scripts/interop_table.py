"""The README's interoperability table: every engine x every FMU kind, run, not typed.

    .venv/bin/python scripts/interop_table.py            # run every cell, rewrite the README block
    .venv/bin/python scripts/interop_table.py --print    # run every cell, print the table only

Each cell runs in its own Python process (an engine that crashes, as ecos does on some FMUs,
costs its cell, not the table) with a time limit, and is one of:

* single FMU kinds (FMI 2.0/3.0, ME/CS): the guidance scene's coil FMU alone, its voltage input
  held at the scene's 10.25 V, 20 ms at 0.5 ms communication steps; the current is compared
  with our master running the FMI 3.0 ME FMU (CVODE, rtol 1e-6), the project's own path;
* SSP kinds: ``cosim export guidance`` (FMI 2.0 or 3.0 CS FMUs; and ``--target fmpy``, whose
  connections carry deviations from the consistent initial values) run to 150 ms (contact is
  at about 105 ms) at 0.5 ms, inputs held over the macro step (``master.extrapolation = 0``,
  the engines' zero-order hold); each engine with its fixed-step Jacobi algorithm, compared with our
  master running the same archive with that algorithm (:func:`cosim.export.engines.run_cosim`);
  our master's row: ``cosim run FILE.ssp`` (the scene's Gauss-Seidel) against the scene's own
  Gauss-Seidel run (also with extrapolation 0).  Contact time from the fingertip and magnet positions, and the fingertip
  trajectory.

"agrees" means a largest deviation below ``AGREE`` (relative to the largest value of the
compared signal); anything else shows the deviation or the engine's own error, shortened.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- interop-table:begin -->", "<!-- interop-table:end -->"
KINDS = {
    "me2": "FMI 2.0 ME",
    "cs2": "FMI 2.0 CS",
    "me3": "FMI 3.0 ME",
    "cs3": "FMI 3.0 CS",
    "ssp2": "SSP (FMI 2.0 CS)",
    "ssp3": "SSP (FMI 3.0 CS)",
    "sspf": "SSP `--target fmpy` (FMI 2.0 CS)",
}
ENGINES = {
    "cosim": "cosim master",
    "fmpy": "FMPy `simulate_fmu`",
    "fmpy-ssp": "FMPy `simulate_ssp`",
    "libcosim": "libcosimpy",
    "ecos": "ecospy",
}
SINGLE_ONLY, SSP_ONLY = {"fmpy"}, {"fmpy-ssp"}
AGREE = 1e-3
"""Largest relative deviation called agreement (each cell shows the measured one): the table is about
whether an engine runs a kind correctly, not about the accuracy of the FMUs' integrators."""
STEP = 5e-4  # communication step [s], the guidance scene's macro step
COIL_STOP = 0.02  # [s] single-FMU runs: 40 steps of the coil's current rise (L/R = 4 ms)
SSP_STOP = 0.15  # [s] SSP runs: contact at about 105 ms
TIMEOUT = 300  # [s] per cell
TIP, TARGET = "finger.tip_position", "target.position"


# ------------------------------------------------------------------ the cases (run in a child process)


def _coil_case(kind: str, out: Path) -> tuple[Path, dict[str, float]]:
    """The coil FMU of ``kind`` and the start values every engine sets (scene parameters, voltage)."""
    from cosim.assembly import builder
    from cosim.config import scene

    assembly = builder.assemble(scene.load("guidance"))
    block = assembly.blocks["coil"]
    starts = dict(zip(block.names("params"), (float(v) for v in block.p0), strict=True))
    starts["voltage"] = float(assembly.fixed_inputs[("coil", "voltage")][0])
    if kind == "me3":
        return assembly.fmus["coil"].path, starts
    from cosim.export import fmus

    exported = {f.unit: f for f in fmus.export_assembly_fmus(assembly, kind, out)}  # type: ignore[arg-type]
    return exported["coil"].path, starts


def _grid(stop: float) -> np.ndarray:
    return STEP * np.arange(1, round(stop / STEP) + 1)


def _single_cosim(path: Path, kind: str, starts: dict[str, float]) -> np.ndarray:
    from cosim.master import global_tolerance
    from cosim.master.settings import MasterSettings
    from cosim.units.fmu_cs import FmuCoSimulationUnit
    from cosim.units.fmu_me import FmuModelExchangeUnit

    params = {k: v for k, v in starts.items() if k != "voltage"}
    unit: Any
    if kind == "me2":  # any FMI 2.0/3.0 ME FMU (CVODE with events); the fast path is FMI 3.0 only
        from cosim.units.fmu_me_events import FmuEventUnit

        unit = FmuEventUnit("coil", path, parameters=params)
    elif kind == "me3":
        unit = FmuModelExchangeUnit("coil", path, parameters=params)
    else:
        unit = FmuCoSimulationUnit("coil", path, parameters=params)
    settings = MasterSettings(algorithm="jacobi", step=STEP, stop_time=COIL_STOP)
    try:
        res = global_tolerance.run(
            [unit], [], settings, {("coil", "voltage"): np.array([starts["voltage"]])}, []
        )
    finally:
        unit.close()
    if res.status == "failed":
        raise RuntimeError(res.message)
    return np.asarray(res.outputs["coil.current"][1:, 0])


def _single_fmpy(path: Path, kind: str, starts: dict[str, float]) -> np.ndarray:
    from fmpy import simulate_fmu

    res = simulate_fmu(
        str(path),
        fmi_type="ModelExchange" if kind.startswith("me") else "CoSimulation",
        stop_time=COIL_STOP,
        output_interval=STEP,
        start_values=starts,
        output=["current"],
    )
    return np.interp(_grid(COIL_STOP), res["time"], res["current"])


def _single_libcosim(path: Path, kind: str, starts: dict[str, float]) -> np.ndarray:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(round(STEP * 1e9))  # integer nanoseconds
    index = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="coil"))
    if index < 0:
        from libcosimpy._internal import get_last_error_message

        raise RuntimeError(get_last_error_message())
    refs = {
        (v.name.decode() if isinstance(v.name, bytes) else v.name): v.reference
        for v in ex.slave_variables(index)
    }
    for name, value in starts.items():
        ex.real_initial_value(index, refs[name], value)
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    out = []
    for _ in range(round(COIL_STOP / STEP)):
        if not ex.step(1):
            from libcosimpy._internal import get_last_error_message

            raise RuntimeError(get_last_error_message())
        out.append(observer.last_real_values(index, [refs["current"]])[0])
    return np.array(out)


def _single_ecos(path: Path, kind: str, starts: dict[str, float]) -> np.ndarray:
    import ecospy

    ecospy.EcosLib.set_log_level("err")
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("coil", str(path))
    structure.add_parameter_set("init", {f"coil::{k}": float(v) for k, v in starts.items()})
    sim = ecospy.EcosSimulation(STEP, structure=structure)
    sim.init(parameter_set="init")
    out = []
    for _ in range(round(COIL_STOP / STEP)):
        sim.step(1)
        out.append(sim.get_real("coil::current"))
    sim.terminate()
    return np.array(out)


def _ssp_case(kind: str, out: Path) -> Path:
    from cosim.export import ssp

    fmi, target = {"ssp2": ("2", "any"), "ssp3": ("3", "any"), "sspf": ("2", "fmpy")}[kind]
    hold = {"master.extrapolation": 0}  # the engines hold the inputs over the step
    return ssp.export_ssp("guidance", out / f"guidance_{kind}.ssp", fmi=fmi, overrides=hold, target=target)


def run_cell(engine: str, kind: str) -> dict[str, Any]:
    """One cell: ``{"status": "agrees" | "differs" | "error", "text": ...}``."""
    with tempfile.TemporaryDirectory(prefix="interop-") as tmp:
        out = Path(tmp)
        if kind.startswith("ssp"):
            return _ssp_cell(engine, _ssp_case(kind, out))
        path, starts = _coil_case(kind, out)
        runner = {
            "cosim": _single_cosim,
            "fmpy": _single_fmpy,
            "libcosim": _single_libcosim,
            "ecos": _single_ecos,
        }
        current = runner[engine](path, kind, starts)
        ref_path, ref_starts = _coil_case("me3", out)
        ref = _single_cosim(ref_path, "me3", ref_starts)
        dev = float(np.max(np.abs(current - ref)) / np.max(np.abs(ref)))
        ok = math.isfinite(dev) and dev <= AGREE
        return {
            "status": "agrees" if ok else "differs",
            "text": f"{'agrees' if ok else 'differs'} (Δi/i {dev:.0e})",
        }


def _ssp_cell(engine: str, path: Path) -> dict[str, Any]:
    from cosim.assembly import builder
    from cosim.config import scene
    from cosim.core.events import contact_time
    from cosim.export import engines

    psets = builder.Builder(scene.load("guidance"), None).psets
    dc = float(psets["coil"].values["contact_radius"] + psets["target"].values["contact_radius"])
    variables = [f"{port}_{c}" for port in (TIP, TARGET) for c in "xyz"]
    if engine == "cosim":  # our master on the archive (the scene's algorithm) against the scene itself
        run, ref = _cosim_ssp(path), _cosim_scene()
    else:  # the engine against our master on the archive with the engine's algorithm
        run = engines.run(engine, path, variables, SSP_STOP, STEP)
        ref = engines.run("cosim", path, variables, SSP_STOP, STEP)
    # contact from the positions: state and constant outputs, read alike by every engine
    ct = contact_time(run.time, engines.distance(run, TIP, TARGET) - dc)
    ct_ref = contact_time(ref.time, engines.distance(ref, TIP, TARGET) - dc)
    tip, tip_ref = engines.vector(run, TIP), engines.vector(ref, TIP)
    dev = float(np.max(np.linalg.norm(tip - tip_ref, axis=1)) / np.max(np.linalg.norm(tip_ref, axis=1)))
    ok = math.isfinite(dev) and dev <= AGREE and abs(ct - ct_ref) <= STEP
    text = f"contact {ct * 1e3:.2f} ms" if math.isfinite(ct) else "no contact"
    return {
        "status": "agrees" if ok else "differs",
        "text": f"{'agrees' if ok else 'differs'}: {text}, Δtip {dev:.0e}",
    }


def _as_run(ds: Any, name: str) -> Any:
    from cosim.export.engines import EngineRun

    values = {f"{TIP}_{c}": np.asarray(ds["finger__tip_position"].values[1:, k]) for k, c in enumerate("xyz")}
    values |= {f"{TARGET}_{c}": np.asarray(ds["target__position"].values[1:, k]) for k, c in enumerate("xyz")}
    return EngineRun(name, np.asarray(ds["time"].values[1:]), values, float(ds.attrs["wall_time"]))


def _cosim_ssp(path: Path) -> Any:
    import cosim

    return _as_run(cosim.run(path, stop_time=SSP_STOP), "cosim")


def _cosim_scene() -> Any:
    import cosim

    # the scene's Gauss-Seidel run (its algorithm "auto" would be the monolithic one)
    ds = cosim.run("guidance", stop_time=SSP_STOP, algorithm="gauss-seidel", extrapolation=0)
    return _as_run(ds, "cosim-scene")


# ------------------------------------------------------------------ the table (parent process)


def _short(text: str, n: int = 70) -> str:
    text = " ".join(str(text).split())
    text = re.sub(r"^(\w+Error|\w+Exception): ", "", text)
    text = re.sub(r"^(cosim|libcosim|ecos|fmpy-ssp): ", "", text)
    text = re.sub(r"/\S+/", "", text)  # no machine paths in the README
    return text if len(text) <= n else text[: n - 1] + "…"


def cell(engine: str, kind: str) -> str:
    if (engine in SINGLE_ONLY and kind.startswith("ssp")) or (
        engine in SSP_ONLY and not kind.startswith("ssp")
    ):
        return "—"
    try:
        proc = subprocess.run(
            [sys.executable, __file__, "--cell", engine, kind],
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return f"✗ no result in {TIMEOUT} s"
    if proc.returncode < 0:
        return f"✗ crashed (signal {-proc.returncode})"
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        err = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        return f"✗ {_short(err[-1] if err else f'exit {proc.returncode}')}"
    res = json.loads(lines[-1])
    mark = {"agrees": "✓", "differs": "≠"}.get(res["status"], "✗")
    return f"{mark} {_short(res['text'])}"


def table() -> str:
    import platform

    import fmpy

    head = "| engine | " + " | ".join(KINDS.values()) + " |"
    rows = [head, "|" + "---|" * (len(KINDS) + 1)]
    for engine, label in ENGINES.items():
        cells = [cell(engine, kind) for kind in KINDS]
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
        print(rows[-1], file=sys.stderr)
    versions = [f"Python {platform.python_version()}", f"FMPy {fmpy.__version__}"]
    for pkg in ("libcosimpy", "ecospy"):
        try:
            from importlib.metadata import version

            versions.append(f"{pkg} {version(pkg)}")
        except Exception:  # not installed
            versions.append(f"{pkg} not installed")
    note = (
        f"\n\nGenerated by `scripts/interop_table.py` ({', '.join(versions)}). ✓ agrees within {AGREE:g} "
        "(relative) with our master; ≠ runs but differs; ✗ the engine's error; — not applicable. "
        "FMPy's `simulate_ssp` starts every connector at 0 (both magnets at the origin in the first step "
        "of the default archive) and loads every FMU as FMI 2.0: it runs the `--target fmpy` archive, whose "
        "connections carry deviations from the initial values; libcosim takes FMI 1.0/2.0 co-simulation "
        'FMUs only (docs/export.md, "SSP and engines").'
    )
    return "\n".join(rows) + note


def rewrite(readme: Path, text: str) -> None:
    src = readme.read_text()
    if BEGIN not in src or END not in src:
        raise SystemExit(f"{readme}: no {BEGIN} ... {END} block")
    head, rest = src.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    readme.write_text(f"{head}{BEGIN}\n{text}\n{END}{tail}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cell", nargs=2, metavar=("ENGINE", "KIND"), help="run one cell (child process)")
    p.add_argument("--print", action="store_true", help="print the table instead of rewriting the README")
    p.add_argument("--readme", type=Path, default=ROOT / "README.md")
    args = p.parse_args(argv)
    if args.cell:
        try:
            res = run_cell(*args.cell)
        except Exception as exc:  # the engine's error is the cell's content
            res = {"status": "error", "text": f"{type(exc).__name__}: {exc}"}
        print(json.dumps(res))
        return 0
    text = table()
    if args.print:
        print(text)
    else:
        rewrite(args.readme, text)
        print(f"rewrote the interoperability table in {args.readme}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
