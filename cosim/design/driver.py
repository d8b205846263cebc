"""The boost-then-hold current driver of a scheduled design, as an FMI 2.0 co-simulation FMU
(docs/design.md, "Current schedule").

The coil part takes a fixed voltage, a fixed current set-point or a connected voltage
(``drive = "connected"``, docs/scenes.md); it has no time-varying set-point of its own.  A
designed boost-then-hold schedule therefore runs as a connected driver: an ``fmu`` part (this
FMU) reads the winding resistance R(T) of the coil (its ``resistance`` output) and sets

    voltage = clamp(i_ref(t) R(T), -voltage_max, voltage_max),
    i_ref(t) = current_boost for t < boost_time, then linearly down to current_hold over
               ramp_time, and current_hold from then on,

so the current follows the schedule within the coil's electrical time constant L/R(T) (a
resistance-compensated voltage drive, like the current driver of docs/physics.md without its
feedback term).  The ramp unloads the contact slowly: a step from the boost to the hold
current releases the contact spring's energy at once and throws the tip off the target (measured:
the tip of a 32 g coil left a 0.5 mm-compressed contact 5 ms after a 3 A -> 0.63 A step and did
not come back, although the hold current holds it statically).  The FMU is written by the project's FMI 2.0 co-simulation exporter
(docs/export.md): the driver is a CasADi block ``f(x, u, p) -> (xdot, y)`` with one state, its
clock ``t - t0`` (``xdot = 1``, integrated exactly by the embedded Radau IIA), cached by content
hash and copied next to the design's scene (a build product, not a committed binary).
"""

from __future__ import annotations

import filecmp
import shutil
from pathlib import Path

import casadi as ca

from cosim.export.fmus import ExportBlock, ScalarVar, export_block

NAME = "design_driver"
PARAMETERS = (  # name, unit, default, description
    ("current_boost", "A", 0.5, "current set-point before boost_time"),
    ("current_hold", "A", 0.1, "current set-point from boost_time + ramp_time on"),
    ("boost_time", "s", 0.1, "end of the boost"),
    ("ramp_time", "s", 0.02, "duration of the linear ramp from the boost to the hold current"),
    ("voltage_max", "V", 12.0, "supply voltage (ceiling of the driver)"),
)
EDGE = 1e-9
"""Relative tolerance [1] of the schedule's switching times (of max(boost_time, 1 s)): a clock
reading within it of an edge counts as past it, so a macro-step grid point on the edge switches."""


def current_reference(clock: ca.MX, ib: ca.MX, ih: ca.MX, tb: ca.MX, tr: ca.MX) -> ca.MX:
    """i_ref [A] at ``clock`` [s]: ``ib`` before ``tb``, a linear ramp to ``ih`` over ``tr``, then ``ih``."""
    t = clock - tb
    eps = EDGE * ca.fmax(tb, 1.0)
    ramp = ib + (ih - ib) * t / tr
    return ca.if_else(t + eps < 0, ib, ca.if_else(t + eps < tr, ramp, ih))


def block() -> ExportBlock:
    """The driver as an export block: state ``clock`` [s], input ``resistance`` [Ohm], the
    :data:`PARAMETERS`, output ``voltage`` [V] = clamp(i_ref(clock) R, -voltage_max, voltage_max)."""
    x, u, p = ca.MX.sym("x", 1), ca.MX.sym("u", 1), ca.MX.sym("p", len(PARAMETERS))
    ib, ih, tb, tr, vmax = (p[k] for k in range(len(PARAMETERS)))
    v = ca.fmin(ca.fmax(current_reference(x[0], ib, ih, tb, tr) * u[0], -vmax), vmax)
    f = ca.Function(NAME, [x, u, p], [ca.MX.ones(1), v], ["x", "u", "p"], ["xdot", "y"])
    return ExportBlock(
        name=NAME,
        function=f,
        states=(ScalarVar("clock", "s", "time since the start of the run", 0.0),),
        inputs=(ScalarVar("resistance", "Ohm", "winding resistance R(T) of the driven coil", 25.0),),
        params=tuple(ScalarVar(n, unit, doc, value) for n, unit, value, doc in PARAMETERS),
        outputs=(ScalarVar("voltage", "V", "coil voltage clamp(i_ref(t) R, -voltage_max, voltage_max)"),),
        description="Boost-then-hold current driver: voltage = clamp(i_ref(t) R, -voltage_max, voltage_max)",
    )


def build(out_dir: Path) -> Path:
    """``out_dir/design_driver.fmu`` (FMI 2.0 co-simulation), built once per content hash."""
    source, _ = export_block(block(), "cs2")
    target = Path(out_dir) / f"{NAME}.fmu"
    if not (target.exists() and filecmp.cmp(source, target, shallow=False)):
        shutil.copyfile(source, target)
    return target


RAMP_TIME = 0.02
"""Ramp [s] from the boost to the hold current: about 15 periods sqrt(m/k) of a 40 g tip on the
guidance scene's 2e4 N/m contact (1.4 ms), so the contact unloads quasi-statically.  The design's
thermal constraint counts the ramp at the boost current (an upper bound)."""


def scene_parts(
    coil: str, current_boost: float, current_hold: float, boost_time: float, supply: float
) -> tuple[dict[str, object], list[dict[str, str]]]:
    """The driver's ``fmu`` part table and its two connections (coil resistance in, voltage out)."""

    def q(value: float, unit: str) -> dict[str, object]:
        return {"value": float(value), "unit": unit}

    part: dict[str, object] = {
        "type": "fmu",
        "path": f"{NAME}.fmu",
        "interface": "co-simulation",
        "parameters": {
            "current_boost": q(current_boost, "A"),
            "current_hold": q(current_hold, "A"),
            "boost_time": q(boost_time, "s"),
            "ramp_time": q(RAMP_TIME, "s"),
            "voltage_max": q(supply, "V"),
        },
    }
    connections = [
        {"from": f"{coil}.resistance", "to": "driver.resistance"},
        {"from": "driver.voltage", "to": f"{coil}.voltage"},
    ]
    return part, connections
