"""Every bundled scene under both electromagnet core laws (README, "The paper's scenes").

Runs each scene of ``models/scenes/`` through :func:`cosim.run` twice: with the paper's core law
(the default) and with every coil part's ``core_law = "soft_iron"``.  The analysis scenes that
read a coil parameter set directly (``thin_object``) get a copy of it whose ``core_remanence``
and ``core_current_scale`` are the soft-iron law's saturation polarisation and current scale:
without residual the two laws have the same form ``b tanh(i / c)``
(:func:`cosim_models.magnetics.core_moment_constants`), so that copy *is* the soft-iron law.
Prints a markdown table of the outcomes and the coil's moment at its steady current.

Usage: ``.venv/bin/python benchmarks/core_law_scenes.py [SCENE ...]`` (a few minutes).
"""

from __future__ import annotations

import argparse
import json
import re
import tempfile
import time
from pathlib import Path
from typing import Any

from cosim_models.magnetics import coil_moment, core_moment_constants

import cosim
from cosim.config import params
from cosim.config import scene as scene_mod
from cosim.parts import coil as coil_part

SCENES = Path(__file__).resolve().parents[1] / "models" / "scenes"


def soft_iron_copy(directory: Path, name: str) -> Path:
    """A copy of coil parameter set ``name`` that evaluates the soft-iron law (no residual)."""
    pset = params.load(name, "coil")
    b, c = core_moment_constants(pset.values, "soft_iron")
    text = pset.text
    text = re.sub(
        r"^core_remanence = .*$",
        f'core_remanence = {{ value = {b!r}, unit = "T", source = "soft_iron law: J_s" }}',
        text,
        flags=re.M,
    )
    text = re.sub(
        r"^core_current_scale = .*$",
        f'core_current_scale = {{ value = {c!r}, unit = "A", source = "soft_iron law: i_s" }}',
        text,
        flags=re.M,
    )
    path = directory / f"{name}_soft_iron.toml"
    path.write_text(text)
    return path


def overrides(sc: scene_mod.Scene, directory: Path) -> dict[str, Any]:
    """The edits that put every coil of scene ``sc`` on the soft-iron law."""
    out: dict[str, Any] = {}
    for name, part in sc.parts.items():
        if part["type"] == "coil":
            out[f"parts.{name}.core_law"] = "soft_iron"
    if sc.analysis is not None and "coil" in sc.analysis:
        out["analysis.coil"] = str(soft_iron_copy(directory, sc.analysis["coil"]))
    return out


def moments(sc: scene_mod.Scene, law: str) -> str:
    """The coils' moments [A·m²] at their steady currents."""
    parts = []
    for part in sc.parts.values():
        if part["type"] == "coil":
            values = params.load(part["parameters"], "coil").values
            i = coil_part.steady_current(part, values)
            parts.append(f"{abs(float(coil_moment(i, values, law))):.3f}")
    return ", ".join(parts) or "–"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes", nargs="*")
    args = ap.parse_args()
    names = args.scenes or sorted(p.stem for p in SCENES.glob("*.toml"))
    print(
        "| scene | coil moment [A·m²] paper / soft iron | outcome, paper's core law | outcome, soft-iron core law |"
    )
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            sc = scene_mod.load(name)
            edits = overrides(sc, Path(tmp))
            row = []
            for edit in ({}, edits):
                t0 = time.perf_counter()
                ds = cosim.run(name, overrides=edit or None)
                outcome = ds.attrs.get("outcome", "")
                if isinstance(outcome, str) and outcome.startswith("["):
                    outcome = "; ".join(json.loads(outcome))
                outcome = str(outcome).replace("\n", "; ")
                row.append(f"{outcome} ({ds.attrs.get('status', '-')}, {time.perf_counter() - t0:.0f} s)")
            m = f"{moments(sc, 'paper')} / {moments(sc, 'soft_iron')}"
            print(f"| `{name}` | {m} | {row[0]} | {row[1]} |", flush=True)


if __name__ == "__main__":
    main()
