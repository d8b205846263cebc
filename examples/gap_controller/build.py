"""Build the example controller FMU from its C source: ``gap_controller.fmu`` (FMI 2.0 co-simulation).

    .venv/bin/python examples/gap_controller/build.py [--out DIR]

compiles ``gap_controller.c`` with the C compiler (``$CC``, default ``gcc``) against the FMI 2.0
headers shipped with FMPy and zips the shared library, ``modelDescription.xml`` and the source
into ``DIR/gap_controller.fmu`` (default: this folder, next to the example scene, which names the
FMU by a path relative to itself).  The FMU is a build product, not a committed binary.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import fmpy

HERE = Path(__file__).resolve().parent
NAME = "gap_controller"


def _platform() -> tuple[str, str]:
    """The FMI 2.0 binaries folder and shared-library suffix of this machine."""
    if sys.platform.startswith("linux"):
        return "linux64", ".so"
    if sys.platform == "darwin":
        return "darwin64", ".dylib"
    raise SystemExit(f"build.py: no FMI 2.0 binary layout for platform {sys.platform}")


def build(out_dir: Path = HERE) -> Path:
    """Compile and pack the FMU into ``out_dir``; return its path."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise SystemExit(f"build.py: C compiler '{cc}' not found (install gcc or set CC)")
    folder, suffix = _platform()
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{NAME}.fmu"
    with tempfile.TemporaryDirectory() as tmp:
        lib = Path(tmp) / f"{NAME}{suffix}"
        cmd = [
            cc,
            "-shared",
            "-fPIC",
            "-O2",
            "-Wall",
            f"-I{include}",
            str(HERE / f"{NAME}.c"),
            "-o",
            str(lib),
        ]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise SystemExit(f"build.py: compiling {NAME}.c failed:\n{done.stderr}")
        with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
            z.write(HERE / "modelDescription.xml", "modelDescription.xml")
            z.write(lib, f"binaries/{folder}/{NAME}{suffix}")
            z.write(HERE / f"{NAME}.c", f"sources/{NAME}.c")
    return target


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE, help="output folder (default: this folder)")
    print(build(p.parse_args(argv).out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
