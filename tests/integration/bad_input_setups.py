"""Setup functions of bad-input corpus cases (``setup = "NAME"`` in a case file).

Each is ``NAME(tmp: Path) -> None`` and prepares files in the case's directory ``tmp``
that a plain ``[[files]]`` entry cannot describe (built FMUs, corrupt caches).
Cases of the output and cache classes (helper H15b) prefix their functions ``h15b_``.
"""

from __future__ import annotations

from pathlib import Path


def _schedule_file(tmp: Path, scene_name: str, scene_text: str, volts: float = 1.0) -> None:
    """{tmp}/schedule.h5: a minimal schedule dataset (two intervals at ``volts``) recording ``scene_name``."""
    import json

    import numpy as np
    import xarray as xr

    from cosim.assembly import results

    ds = xr.Dataset(
        {
            "node_time": (("node",), np.array([0.0, 0.1, 0.2]), {"units": "s", "long_name": "node time"}),
            "interval_voltage": (("interval",), np.full(2, volts), {"units": "V", "long_name": "voltage"}),
        }
    )
    ds.attrs.update(
        coil="coil",
        target="target",
        problem="soft_landing",
        settings=json.dumps({}),
        scene_name=scene_name,
        scene_text=scene_text,
    )
    results.write(ds, tmp / "schedule.h5")


def schedule_of_another_scene(tmp: Path) -> None:
    """A schedule made for the scene 'guidance_soft_landing' (replayed on another scene)."""
    from cosim_models import SCENES_DIR

    _schedule_file(tmp, "guidance_soft_landing", (SCENES_DIR / "guidance_soft_landing.toml").read_text())


def schedule_of_a_megavolt(tmp: Path) -> None:
    """A schedule of the right scene whose voltage is 1e6 V."""
    from cosim_models import SCENES_DIR

    text = (SCENES_DIR / "guidance_soft_landing.toml").read_text()
    _schedule_file(tmp, "guidance_soft_landing", text, volts=1e6)


def schedule_of_a_changed_scene(tmp: Path) -> None:
    """A schedule whose recorded scene text differs from the bundled scene file of the same name."""
    _schedule_file(tmp, "guidance_soft_landing", "# an older version of the scene\n")


def _h15b_coil_cache(tmp: Path) -> tuple[Path, Path]:
    """{tmp}/fmus holding copies (FMU and record) of the session's thermal and isothermal coil and
    finger FMUs; returns the paths of the two coil copies (thermal, isothermal)."""
    import shutil

    from cosim.assembly import build
    from cosim.config import params
    from cosim.parts import coil, finger

    cache = tmp / "fmus"
    cache.mkdir()
    pset = params.load("paper_coil", "coil")
    blocks = [coil.fmu_block(pset, True), coil.fmu_block(pset, False)]
    blocks.append(finger.fmu_block(params.load("pneuflex", "finger")))
    copies = []
    for block in blocks:
        src = build.build(block).path  # the session's cache (COSIM_FMU_DIR is not set yet)
        shutil.copy(src, cache / src.name)
        shutil.copy(build.record_path(src), cache / build.record_path(src).name)
        copies.append(cache / src.name)
    return copies[0], copies[1]


def h15b_damaged_coil_fmu(tmp: Path) -> None:
    """The thermal coil's cached FMU truncated to 1000 bytes (its record left as it was)."""
    thermal, _ = _h15b_coil_cache(tmp)
    thermal.write_bytes(thermal.read_bytes()[:1000])


def h15b_substituted_coil_fmu(tmp: Path) -> None:
    """The two coil FMUs swapped, each with its record: the isothermal coil under the thermal
    coil's name and the other way round (whichever one a scene uses is a substitute)."""
    from cosim.assembly import build

    thermal, iso = _h15b_coil_cache(tmp)
    swapped = {p: (p.read_bytes(), build.record_path(p).read_bytes()) for p in (thermal, iso)}
    for dst, src in ((thermal, iso), (iso, thermal)):
        dst.write_bytes(swapped[src][0])
        build.record_path(dst).write_bytes(swapped[src][1])
