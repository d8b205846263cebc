"""FMU build: CasADi symbolic blocks -> FMI 3.0 model-exchange FMUs in ``fmus/``.

Each :class:`cosim_models.block.Block` is exported with
``DaeBuilder.export_fmu``, compiled with gcc (FMI headers from the fmpy
package), patched and packed.  FMUs are cached by content hash: the hash
covers the source of every module in ``models/``, the block's parameter
values, initial states and options, and the CasADi version, so an FMU is
rebuilt exactly when the model source or its parameters change.  A cached FMU
is used only when its SHA-256 matches its record ``NAME-HASH.json``
(:func:`cache_problem`); a damaged or substituted entry is rebuilt, under the
entry's lock, and written atomically (docs/reliability.md, "Files, caches and
outputs").

Post-processing of CasADi's ``modelDescription.xml`` (documented in the
README): a ``<UnitDefinitions>`` element is added for every unit the model
uses (CasADi writes the ``unit`` attributes but not their definitions, which
FMPy's validator reports), and ``variableNamingConvention`` is set to
``flat`` because CasADi's helper variables (``der(x)``,
``__assign__der(x)__``) are not legal structured names; and the ``start``
values of parameters and states, which CasADi prints with 6 significant
digits, are rewritten with the block's exact values.

Post-processing of CasADi's C wrapper (BUILD_FORMAT 3, :mod:`cosim.assembly.fmu_fixes`, for
importers other than FMPy): unknown value references return ``fmi3Error`` instead of reading out
of bounds; ``time`` gets value reference 0 (CasADi writes 4294967295) and can be read; the
not-implemented functions return ``fmi3Error`` instead of ``fmi3Fatal``.  Compilation (BUILD_FORMAT
4): the model and wrapper at ``-O2`` without contraction to FMA (:data:`fmu_fixes.COMPILER_FLAGS`;
CasADi's shell compiler gives no optimisation level), the directional derivatives at ``-O0`` as
before: the same numbers bit for bit, the finger's right-hand side 5.7× cheaper.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import fmpy
import fmpy.validation
from cosim_models import MODELS_DIR
from cosim_models.block import Block, build_dae

from cosim.assembly import fmi_units, fmu_fixes
from cosim.core import files
from cosim.errors import BuildError, CacheError

BUILD_FORMAT = 4
"""Version of the export post-processing; part of the content hash."""
CASADI_VERSION = str(getattr(ca, "__version__", "unknown"))
log = logging.getLogger(__name__)


def fmu_dir() -> Path:
    """Where FMUs are built and looked up: ``$COSIM_FMU_DIR`` or ``<repo>/fmus``."""
    env = os.environ.get("COSIM_FMU_DIR")
    path = Path(env) if env else MODELS_DIR.parent / "fmus"
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        where = f"COSIM_FMU_DIR={env}" if env else str(path)
        raise CacheError(f"{where}: cannot be the FMU cache: {(exc.strerror or str(exc)).lower()}") from None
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
    """A cached FMU: ``path``, the block's ``content_hash`` and ``note`` (why it was rebuilt, or "")."""

    name: str
    path: Path
    content_hash: str
    note: str = ""

    @property
    def sha256(self) -> str:
        return file_sha256(self.path)


def file_sha256(path: Path) -> str:
    return files.sha256_file(path)


BUILD_LOCK_WAIT_SECONDS = 900.0
"""How long a build waits for another process building the same FMU [s]."""


def record_path(fmu: Path) -> Path:
    """The record of a cached FMU: ``NAME-HASH.json`` beside it (name, content hash, SHA-256)."""
    return fmu.with_suffix(".json")


def _read_record(fmu: Path) -> dict[str, Any] | None:
    try:
        meta = json.loads(record_path(fmu).read_text())
    except (OSError, ValueError):
        return None
    return meta if isinstance(meta, dict) else None


def cache_problem(fmu: Path, content: str | None = None) -> str:
    """Why the cached FMU at ``fmu`` cannot be used ("" if it can): no file, no record, another
    content hash than ``content`` (a substituted record), or a SHA-256 other than the recorded one
    (truncated, bit-flipped or substituted file)."""
    if not fmu.is_file():
        return "not built"
    meta = _read_record(fmu)
    if meta is None:
        return f"no readable record {record_path(fmu).name}"
    recorded = str(meta.get("content_hash", ""))
    named = fmu.stem.rsplit("-", 1)[-1]  # NAME-HASH.fmu: the first 12 hex digits of the content hash
    if (content is not None and recorded != content) or not recorded.startswith(named):
        return "its record belongs to another model (content hash differs)"
    actual = file_sha256(fmu)
    if meta.get("sha256") != actual:
        return f"SHA-256 {actual[:12]} differs from the recorded {str(meta.get('sha256'))[:12]}"
    return ""


def cached(block: Block) -> Path:
    """Where the FMU of ``block`` is cached (it may be absent or fail :func:`cache_problem`)."""
    return fmu_dir() / f"{block.name}-{content_hash(block)[:12]}.fmu"


def compiler() -> str:
    """The C compiler CasADi's shell importer will call; a one-line error if absent."""
    cc = shutil.which("gcc")
    if cc is None:
        raise BuildError(
            "no C compiler: building FMUs needs gcc on PATH (Debian/Ubuntu: apt-get install gcc)"
        )
    return cc


def rebuild_compiler(target: Path, what: str, problem: str) -> str:
    """:func:`compiler` for (re)building the cached ``target`` (a ``what``) because of ``problem``.

    Without a compiler, a ``target`` that exists (and so failed its check) is a
    :class:`~cosim.errors.CacheError`; one that does not is the :class:`BuildError`.  A rebuild of
    an existing ``target`` is logged as a warning naming the problem."""
    try:
        cc = compiler()
    except BuildError as exc:
        if target.exists():
            raise CacheError(
                f"{target}: the cached {what} fails its check and cannot be rebuilt: {exc}"
            ) from None
        raise
    if target.exists():
        log.warning("rebuilding %s: %s", target.name, problem)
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
    fmu_fixes.patch_time_reference(root)
    # CasADi writes start values with 6 significant digits: restore them exactly
    for el in root.iter():
        name = el.get("name")
        if name in starts and el.get("start") is not None:
            el.set("start", repr(float(starts[name])))
    defs = fmi_units.unit_definitions(str(el.get("unit")) for el in root.iter() if el.get("unit"))
    if defs is not None and root.find("UnitDefinitions") is None:
        children = list(root)
        index = next(
            (k for k, el in enumerate(children) if el.tag not in ("ModelExchange", "CoSimulation")), 0
        )
        root.insert(index, defs)
    ET.indent(tree)
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def build(block: Block, force: bool = False) -> BuiltFMU:
    """Build (or reuse) the FMU of ``block``; returns its path and hash.

    A cached FMU is used only when its SHA-256 matches its record (:func:`cache_problem`);
    otherwise it is rebuilt (``note`` says why).  Builds of one FMU by several processes take
    turns on the entry's lock; the second finds the first's result."""
    digest = content_hash(block)
    target = fmu_dir() / f"{block.name}-{digest[:12]}.fmu"
    problem = "forced" if force else cache_problem(target, digest)
    if not problem:
        return BuiltFMU(block.name, target, digest)
    with files.lock(target, "FMU cache entry", wait=BUILD_LOCK_WAIT_SECONDS):
        if not force and not cache_problem(target, digest):
            return BuiltFMU(block.name, target, digest)  # built by another process meanwhile
        _compile(block, target, problem)
        meta = {
            "name": block.name,
            "content_hash": digest,
            "sha256": file_sha256(target),
            "casadi": CASADI_VERSION,
            "options": {k: str(v) for k, v in block.options.items()},
        }
        files.atomic_write_text(record_path(target), json.dumps(meta, indent=2), "FMU record")
    return BuiltFMU(block.name, target, digest, "" if problem == "not built" else f"rebuilt: {problem}")


def _compile(block: Block, target: Path, problem: str) -> None:
    """Export, compile, patch and pack ``block`` into ``target`` (atomically); ``problem``: why."""
    rebuild_compiler(target, "FMU", problem)
    dae = build_dae(block)
    include = Path(fmpy.__file__).resolve().parent / "c-code"
    with tempfile.TemporaryDirectory(prefix=f"cosim-build-{block.name}-") as tmp:
        work = Path(tmp)
        with _chdir(work):
            try:
                sources = dae.export_fmu({"no_warning": True})
                starts = dict(zip(block.names("params"), block.p0, strict=True))
                starts.update(zip(block.names("states"), block.x0, strict=True))
                _patch_model_description(work / "modelDescription.xml", starts)
                fmu_fixes.patch_wrapper(work / f"{block.name}_wrap.c")
                fmu_fixes.patch_model_code(work / f"{block.name}.c", block.name)
                flags = {"compiler_flags": list(fmu_fixes.COMPILER_FLAGS)}
                sources = dae.compile_fmu(
                    sources, {"include_dirs": [str(include)], "compiler_options": flags}
                )
                packed = dae.pack_fmu(sources, {})
            except RuntimeError as exc:
                first = str(exc).strip().splitlines()[-1] if str(exc).strip() else "unknown error"
                raise BuildError(f"building FMU '{block.name}' failed: {first}") from None
        packed_bytes = (work / packed).read_bytes()
    files.atomic_write_bytes(target, packed_bytes, "FMU")


def validate(path: Path) -> list[str]:
    """Problems with the FMU at ``path`` (empty if none): its SHA-256 against its record (every FMU in
    the cache has one, :func:`cache_problem`), then FMPy's validator.  A path that is not a regular
    file is a one-line :class:`~cosim.errors.CosimIOError`."""
    path = files.check_input(path, "FMU")
    problems = []
    if record_path(path).exists():
        problem = cache_problem(path)
        if problem:
            problems.append(
                f"fails its cache check: {problem} (corrupt or substituted; 'cosim fmus build' rebuilds it)"
            )
    if not zipfile.is_zipfile(path):
        return [*problems, "not an FMU: not a zip archive (truncated, or another kind of file)"]
    try:
        problems += list(fmpy.validation.validate_fmu(str(path)))
    except Exception as exc:  # noqa: BLE001 - a damaged archive can fail in many ways: report it
        problems.append(f"FMPy cannot read it: {type(exc).__name__}: {' '.join(str(exc).split())}")
    return problems


def listing() -> list[dict[str, str]]:
    """The FMUs in :func:`fmu_dir`: file, name, size, the file's actual SHA-256 and ``status``
    ("ok" or why the entry fails :func:`cache_problem`)."""
    rows = []
    for fmu in sorted(fmu_dir().glob("*.fmu")):
        meta = _read_record(fmu) or {}
        rows.append(
            {
                "file": fmu.name,
                "name": str(meta.get("name", fmu.stem)),
                "size_kB": f"{fmu.stat().st_size / 1024:.0f}",
                "sha256": file_sha256(fmu)[:16],
                "status": cache_problem(fmu) or "ok",
            }
        )
    return rows
