"""Integrator route of the exported co-simulation FMUs: accuracy per cost, side by side.

Usage: ``python benchmarks/bench_export_cs.py [--out benchmarks/results_export.md]``

Measures, in one run on this machine (docs/export.md, "Choosing the integrator"):

1. route (a), CasADi's ``integrator("collocation", {"simplify": True, "rootfinder": "fast_newton"})``
   generated as C: the size of the C of one step, for the coil and the finger;
2. the embedded Radau IIA step (route chosen, ``templates/cosim_core.h``) at three tolerances, and
   route (b)'s stand-in, SUNDIALS CVODE BDF (the model-exchange FMU under our master, the CVODE that
   FMPy ships; a static ``libsundials_cvode.a`` needs ``apt-get install libsundials-dev``, which a
   fresh machine with only Python and gcc does not have): error against a reference (the ME FMU
   at rtol 1e-11) and wall time per 0.5 ms macro step, coil and finger (step load on the tip);
3. the cost of restarting the internal integrator at every doStep (step size and Jacobian
   forgotten: ``-DCOSIM_RESTART_EACH_STEP``);
4. the guidance scene (stiff pole-face contact) with every model-exchange unit replaced by its
   FMI 3.0 CS FMU, through our master: contact time, tip error and wall time against the ME run.
"""

from __future__ import annotations

import argparse
import subprocess
import time
from pathlib import Path
from typing import Any

import casadi as ca
import fmpy
import numpy as np

from cosim.assembly.builder import assemble, simulate
from cosim.config import scene as scene_mod
from cosim.core.events import contact_time
from cosim.export import fmus
from cosim.master import MasterSettings, global_tolerance
from cosim.units import FmuModelExchangeUnit
from cosim.units.fmu_cs import FmuCoSimulationUnit

STEP = 5e-4
STOP = 0.05
LOAD = {"finger": {"force_y": 0.05}, "coil": {}}


def route_a(block: Any, tmp: Path) -> tuple[int, float, float, Any]:
    """The route (a) step ``x(t + h) = S(x(t), [u; p; h])`` as C: size, codegen and gcc times,
    and the compiled function (loaded with ``casadi.external``)."""
    nx, nu, npar = len(block.states), len(block.inputs), len(block.params)
    x, up = ca.MX.sym("x", nx), ca.MX.sym("up", nu + npar + 1)
    xdot, _ = block.function(x, up[:nu], up[nu : nu + npar])
    t0 = time.perf_counter()
    opts = {"simplify": True, "rootfinder": "fast_newton", "number_of_finite_elements": 1}
    integ = ca.integrator("step", "collocation", {"x": x, "p": up, "ode": up[-1] * xdot}, 0.0, 1.0, opts)
    name = f"routea_{block.name}"
    step = ca.Function(name, [x, up], [integ(x0=x, p=up)["xf"]])
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(step)
    cg.generate(str(tmp) + "/")
    gen = time.perf_counter() - t0
    src, lib = tmp / f"{name}.c", tmp / f"{name}.so"
    t0 = time.perf_counter()
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", str(src), "-o", str(lib), "-lm"], check=True)
    return src.stat().st_size, gen, time.perf_counter() - t0, ca.external(name, str(lib))


def route_a_run(assembly: Any, name: str, step: Any) -> tuple[np.ndarray, float]:
    """Fixed steps of route (a), one collocation element per macro step (no error control)."""
    block = assembly.blocks[name]
    fixed = {
        k[1]: float(np.ravel(v)[0])
        for k, v in assembly.fixed_inputs.items()
        if k[0] == name and np.size(v) == 1
    }
    u = np.array([fixed.get(v.name, LOAD[name].get(v.name, 0.0)) for v in block.inputs])
    up = np.concatenate([u, np.asarray(block.p0), [STEP]])
    x = np.asarray(block.x0, dtype=float)
    outs = [np.asarray(block.function(x, u, block.p0)[1]).ravel()]
    t0 = time.perf_counter()
    for _ in range(round(STOP / STEP)):
        x = np.asarray(step(x, up)).ravel()
        outs.append(np.asarray(block.function(x, u, block.p0)[1]).ravel())
    wall = time.perf_counter() - t0
    y = np.array(outs)
    return (y[:, :3] if name == "finger" else y[:, :1]), wall


def me_run(assembly: Any, name: str, rtol: float, inputs: dict[str, float]) -> tuple[np.ndarray, float]:
    block = assembly.blocks[name]
    unit = FmuModelExchangeUnit(
        name,
        assembly.fmus[name].path,
        parameters=dict(zip(block.names("params"), block.p0, strict=True)),
        initial_states=np.asarray(block.x0),
        rtol=rtol,
    )
    fixed = {k: v for k, v in assembly.fixed_inputs.items() if k[0] == name}
    for port_name, port in unit.inputs.items():
        if (name, port_name) not in fixed:
            fixed[(name, port_name)] = np.array([inputs.get(n, 0.0) for n in port.names])
    t0 = time.perf_counter()
    settings = MasterSettings(
        algorithm="jacobi", step=STEP, stop_time=STOP, extrapolation=1, cvode_history=True
    )
    res = global_tolerance.run([unit], [], settings, fixed)
    wall = time.perf_counter() - t0
    unit.close()
    key = "finger.tip_position" if name == "finger" else "coil.current"
    return np.asarray(res.outputs[key]), wall


def cs_run(path: Path, name: str, rtol: float, inputs: dict[str, float]) -> tuple[np.ndarray, float]:
    names = [f"tip_position_{c}" for c in "xyz"] if name == "finger" else ["current"]
    t0 = time.perf_counter()
    res = fmpy.simulate_fmu(
        str(path),
        stop_time=STOP,
        output_interval=STEP,
        relative_tolerance=rtol,
        start_values=inputs,
        output=names,
    )
    wall = time.perf_counter() - t0
    return np.column_stack([res[n] for n in names]), wall


def accuracy_rows(assembly: Any, route_a_steps: dict[str, Any]) -> list[str]:
    rows = [
        "| block | integrator | rtol | max error / max value | wall per macro step [ms] |",
        "|---|---|---|---|---|",
    ]
    n_steps = round(STOP / STEP)
    for name in ("coil", "finger"):
        ref, _ = me_run(assembly, name, 1e-11, LOAD[name])
        scale = float(np.max(np.abs(ref)))
        eb = fmus.unit_block(assembly, next(u for u in assembly.units if u.name == name))
        for defines, label in (
            ((), "Radau IIA (CS FMU)"),
            (("COSIM_RESTART_EACH_STEP",), "Radau IIA, restart each doStep"),
        ):
            path, _ = fmus.export_block(eb, "cs3", STOP, STEP, defines=defines)
            for rtol in (1e-4, 1e-6, 1e-8):
                y, wall = cs_run(path, name, rtol, LOAD[name])
                err = float(np.max(np.abs(y - ref))) / scale
                rows.append(f"| {name} | {label} | {rtol:g} | {err:.1e} | {wall / n_steps * 1e3:.3f} |")
        y, wall = route_a_run(assembly, name, route_a_steps[name])
        err = float(np.max(np.abs(y - ref))) / scale
        rows.append(
            f"| {name} | route (a), fixed step, no error control | - | {err:.1e} | {wall / n_steps * 1e3:.3f} |"
        )
        for rtol in (1e-4, 1e-6, 1e-8):
            y, wall = me_run(assembly, name, rtol, LOAD[name])
            err = float(np.max(np.abs(y - ref))) / scale
            rows.append(
                f"| {name} | CVODE BDF (ME FMU, master) | {rtol:g} | {err:.1e} | {wall / n_steps * 1e3:.3f} |"
            )
    return rows


def guidance_rows(out_dir: Path) -> list[str]:
    sc = scene_mod.load("guidance")
    me = assemble(sc)
    t0 = time.perf_counter()
    res_me = simulate(me)
    wall_me = time.perf_counter() - t0
    cs = assemble(sc)
    exported = {e.unit: e for e in fmus.export_assembly_fmus(cs, "cs3", out_dir)}
    for k, unit in enumerate(cs.units):
        if isinstance(unit, FmuModelExchangeUnit):
            unit.close()
            cs.units[k] = FmuCoSimulationUnit(unit.name, exported[unit.name].path)
    t0 = time.perf_counter()
    res_cs = simulate(cs)
    wall_cs = time.perf_counter() - t0
    gap = "magnetics.gap_coil_target"
    ct_me = contact_time(res_me.time, res_me.outputs[gap][:, 0])
    ct_cs = contact_time(res_cs.time, res_cs.outputs[gap][:, 0])
    tip = "finger.tip_position"
    err = float(np.max(np.abs(res_cs.outputs[tip] - res_me.outputs[tip])))
    return [
        "| guidance (0.6 s, 0.5 ms Gauss-Seidel) | contact time [ms] | max tip difference [m] | wall [s] |",
        "|---|---|---|---|",
        f"| ME FMUs + CVODE (our master) | {ct_me * 1e3:.3f} | (reference) | {wall_me:.1f} |",
        f"| FMI 3.0 CS FMUs (our master) | {ct_cs * 1e3:.3f} | {err:.1e} | {wall_cs:.1f} |",
    ]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="benchmarks/results_export.md")
    args = p.parse_args(argv)
    tmp = Path(args.out).with_suffix("")
    tmp.mkdir(parents=True, exist_ok=True)
    sc = scene_mod.load("guidance")
    assembly = assemble(sc)
    lines = ["# Exported CS FMUs: integrator route (benchmarks/bench_export_cs.py)", ""]
    lines += ["## Route (a): CasADi collocation + simplify, generated C of one step", ""]
    lines += ["| block | states | C size [MB] | codegen [s] | gcc -O1 [s] |", "|---|---|---|---|---|"]
    steps = {}
    for name in ("coil", "finger"):
        block = assembly.blocks[name]
        size, gen, cc, steps[name] = route_a(block, tmp)
        lines.append(f"| {name} | {len(block.states)} | {size / 1e6:.2f} | {gen:.1f} | {cc:.1f} |")
        print(lines[-1], flush=True)
    lines += [
        "",
        f"## Accuracy per cost, {STOP * 1e3:.0f} ms at 0.5 ms macro steps (reference: ME FMU, CVODE rtol 1e-11)",
        "",
    ]
    lines += accuracy_rows(assembly, steps)
    lines += ["", "## Guidance through CS FMUs (stiff contact in the loop)", ""]
    lines += guidance_rows(tmp / "guidance")
    for unit in assembly.units:
        unit.close()
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
