"""FMU build: CasADi symbolic blocks -> FMI 3.0 model-exchange FMUs in ``fmus/``.

Each :class:`cosim_models.block.Block` is exported with
``DaeBuilder.export_fmu``, compiled with gcc (FMI headers from the fmpy
package), patched and packed.  FMUs are cached by content hash: the hash
covers the source of every module in ``models/``, the block's parameter
values, initial states and options, and the CasADi version, so an FMU is
rebuilt exactly when the model source or its parameters change.

Post-processing of CasADi's ``modelDescription.xml`` (documented in the
README): a ``<UnitDefinitions>`` element is added for every unit the model
uses (CasADi writes the ``unit`` attributes but not their definitions, which
FMPy's validator reports), and ``variableNamingConvention`` is set to
``flat`` because CasADi's helper variables (``der(x)``,
``__assign__der(x)__``) are not legal structured names; and the ``start``
values of parameters and states, which CasADi prints with 6 significant
digits, are rewritten with the block's exact values.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import fmpy
import fmpy.validation
from cosim_models import MODELS_DIR
from cosim_models.block import Block, build_dae

from cosim.core import quantities
from cosim.errors import BuildError

BUILD_FORMAT = 2
"""Version of the export post-processing; part of the content hash."""
CASADI_VERSION = str(getattr(ca, "__version__", "unknown"))
_DIM_ATTRS = ("m", "kg", "s", "A", "K", "rad")


def fmu_dir() -> Path:
    """Where FMUs are built and looked up: ``$COSIM_FMU_DIR`` or ``<repo>/fmus``."""
    env = os.environ.get("COSIM_FMU_DIR")
    path = Path(env) if env else MODELS_DIR.parent / "fmus"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _model_sources_digest() -> str:
    h = hashlib.sha256()
    for src in sorted(MODELS_DIR.glob("*.py")):
        h.update(src.name.encode())
        h.update(src.read_bytes())
    return h.hexdigest()


def content_hash(block: Block) -> str:
    """SHA-256 over the model sources, the block's data and the CasADi version."""
    h = hashlib.sha256()
    h.update(_model_sources_digest().encode())
    h.update(
        json.dumps(
            {
                "name": block.name,
                "p0": block.p0,
                "x0": block.x0,
                "options": {k: str(v) for k, v in block.options.items()},
                "casadi": CASADI_VERSION,
                "build_format": BUILD_FORMAT,
            },
            sort_keys=True,
        ).encode()
    )
    return h.hexdigest()


@dataclass(frozen=True)
class BuiltFMU:
    name: str
    path: Path
    content_hash: str

    @property
    def sha256(self) -> str:
        return file_sha256(self.path)


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def compiler() -> str:
    """The C compiler CasADi's shell importer will call; a one-line error if absent."""
    cc = shutil.which("gcc")
    if cc is None:
        raise BuildError(
            "no C compiler: building FMUs needs gcc on PATH (Debian/Ubuntu: apt-get install gcc)"
        )
    return cc


@contextmanager
def _chdir(path: Path) -> Iterator[None]:
    old = Path.cwd()
    os.chdir(path)
    try:
        yield
    finally:
        os.chdir(old)


def _patch_model_description(path: Path, starts: dict[str, float]) -> None:
    tree = ET.parse(path)
    root = tree.getroot()
    root.set("variableNamingConvention", "flat")
    # CasADi writes start values with 6 significant digits: restore them exactly
    for el in root.iter():
        name = el.get("name")
        if name in starts and el.get("start") is not None:
            el.set("start", repr(float(starts[name])))
    units = sorted({str(el.get("unit")) for el in root.iter() if el.get("unit")})
    if units and root.find("UnitDefinitions") is None:
        defs = ET.Element("UnitDefinitions")
        for name in units:
            parsed = quantities.parse(name)
            unit = ET.SubElement(defs, "Unit", {"name": name})
            attrs = {a: str(e) for a, e in zip(_DIM_ATTRS, parsed.dims, strict=True) if e}
            if parsed.factor != 1.0:
                attrs["factor"] = repr(parsed.factor)
            ET.SubElement(unit, "BaseUnit", attrs)
        children = list(root)
        index = next(
            (k for k, el in enumerate(children) if el.tag not in ("ModelExchange", "CoSimulation")), 0
        )
        root.insert(index, defs)
    ET.indent(tree)
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def build(block: Block, force: bool = False) -> BuiltFMU:
    """Build (or reuse) the FMU of ``block``; returns its path and hash."""
    digest = content_hash(block)
    target = fmu_dir() / f"{block.name}-{digest[:12]}.fmu"
    if target.exists() and not force:
        return BuiltFMU(block.name, target, digest)
    compiler()
    dae = build_dae(block)
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    with tempfile.TemporaryDirectory(prefix=f"cosim-build-{block.name}-") as tmp:
        work = Path(tmp)
        with _chdir(work):
            try:
                files = dae.export_fmu({"no_warning": True})
                starts = dict(zip(block.names("params"), block.p0, strict=True))
                starts.update(zip(block.names("states"), block.x0, strict=True))
                _patch_model_description(work / "modelDescription.xml", starts)
                files = dae.compile_fmu(files, {"include_dirs": [str(include)]})
                packed = dae.pack_fmu(files, {})
            except RuntimeError as exc:
                first = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unknown error"
                raise BuildError(f"building FMU '{block.name}' failed: {first}") from None
        partial = target.with_suffix(f".fmu.tmp{os.getpid()}")
        shutil.move(str(work / packed), partial)
        os.replace(partial, target)
    meta = {
        "name": block.name,
        "content_hash": digest,
        "sha256": file_sha256(target),
        "casadi": CASADI_VERSION,
        "options": {k: str(v) for k, v in block.options.items()},
    }
    target.with_suffix(".json").write_text(json.dumps(meta, indent=2))
    return BuiltFMU(block.name, target, digest)


def validate(path: Path) -> list[str]:
    """Problems FMPy's validator reports for the FMU at ``path`` (empty if none)."""
    return list(fmpy.validation.validate_fmu(str(path)))


def listing() -> list[dict[str, str]]:
    """The FMUs in :func:`fmu_dir` with their metadata."""
    rows = []
    for fmu in sorted(fmu_dir().glob("*.fmu")):
        meta_path = fmu.with_suffix(".json")
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        rows.append(
            {
                "file": fmu.name,
                "name": str(meta.get("name", fmu.stem)),
                "size_kB": f"{fmu.stat().st_size / 1024:.0f}",
                "sha256": str(meta.get("sha256", file_sha256(fmu)))[:16],
            }
        )
    return rows
