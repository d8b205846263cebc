"""What a part type is: its declarations and the hooks the assembly calls.

A *part type* (``type = "coil"`` in a scene) owns everything cosim knows about that kind of
part, in one module of :mod:`cosim.parts`:

* ``scene``: the schema of its ``[parts.NAME]`` table (validated by :mod:`cosim.config.scene`);
* ``parameters``: the schema of its parameter file (validated by :mod:`cosim.config.params`),
  derived from the model's own :class:`~cosim_models.block.Var` declarations by
  :func:`parameter_schema`, so a parameter's name, unit and range are written once;
* ``check``: cross-checks of its table once every part of the scene is known;
* ``build``: the units it adds to the assembly, the ports it fixes, the poses it publishes;
* ``report`` and ``outcome``: the dataset variables and the outcome lines its ``[report]`` key
  asks for.

The assembly calls ``build`` part type by part type in ``stage`` order (a coil needs the pose
of the finger it is mounted on, a plate the pose of its coil, ...), and within a stage in the
order the scene lists the parts.  :data:`cosim.parts.REGISTRY` lists the part types.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from cosim_models import PARAMETERS_DIR

from cosim.core.schema import Field
from cosim.errors import InputError

if TYPE_CHECKING:
    import xarray as xr
    from cosim_models.block import Var

    from cosim.assembly.build import BuiltFMU
    from cosim.config.params import ParameterSet
    from cosim.config.scene import Scene
    from cosim.master import LimitMonitor, Result
    from cosim.units import Unit


class BuildContext(Protocol):
    """What a part's ``build`` hook may read and extend (:class:`cosim.assembly.builder.Builder`)."""

    scene: Scene
    src: str
    """The scene file (for error messages)."""
    stop_time: float
    """The run's stop time [s] (bounds that depend on the duration use it)."""
    psets: dict[str, ParameterSet]
    """The parameter set of every part that has one, with the scene's overrides."""
    units: list[Unit]
    fixed: dict[tuple[str, str], np.ndarray]
    """Inputs the scene fixes: ``(unit, port) -> value``."""
    initial: dict[str, dict[str, list[float]]]
    """Initial poses and values recorded in the dataset (``attrs["initial_poses"]``)."""
    pose: dict[str, tuple[np.ndarray, np.ndarray]]
    """Element name -> initial (position [m], axis [1]) for the parts built so far."""
    fixed_pose: set[str]
    """Elements that do not move (their pose is a fixed input of the magnetic block)."""
    omitted: list[str]
    bounds: dict[str, dict[str, Any]]
    monitors: list[LimitMonitor]
    fmus: dict[str, BuiltFMU]

    def fmu_unit(self, name: str, block: Any, fmu_block: Any, x0: np.ndarray | None = None) -> None:
        """Add a model-exchange FMU unit: ``fmu_block`` is built (or found in the cache), the
        scene's ``block`` supplies its parameter values and ``x0`` its initial states."""
        ...

    def of_type(self, kind: str) -> list[tuple[str, dict[str, Any]]]:
        """The scene's parts of type ``kind``, in scene order."""
        ...


LoadParameters = Callable[[str, str, str, str], "ParameterSet"]
"""``load(name_or_path, kind, source, key)``: :func:`cosim.config.params.load`, handed to the
``check`` hooks by the scene loader (a part type may take a default from a parameter set)."""
Check = Callable[[str, str, dict[str, Any], dict[str, dict[str, Any]], LoadParameters], None]
"""``check(source, name, part, parts, load)``: raise :class:`~cosim.errors.InputError` on a bad
table (every part of the scene validated by then); may complete defaults in ``part``."""
Build = Callable[[BuildContext, str, dict[str, Any]], None]
Report = Callable[["Result", Any, dict[str, Any], dict[str, Any], dict[str, tuple[Any, str, str]]], None]
"""``report(result, value, report, data_vars, scalars)``: add dataset variables for the
part type's ``[report]`` key (``value`` is that key's validated value)."""
Outcome = Callable[[Any, "xr.Dataset"], "tuple[xr.Dataset, list[str]]"]
"""``outcome(assembly, ds) -> (ds, lines)``: the outcome lines (and any variables) of the run."""
Expansion = tuple[dict[str, dict[str, Any]], list[tuple[str, str]]]
"""What an ``expand`` hook returns: the raw tables of the parts it stands for (``name -> table``,
validated like tables the scene writes) and the connections between them (``("part.port",
"part.port")`` pairs)."""
Expand = Callable[[str, str, dict[str, Any]], Expansion]
"""``expand(source, name, part) -> (parts, connections)``: one scene part as several parts and
the connections between them (the ``hand`` part: its fingers, named ``NAME_FINGER``).  The
scene loader runs it on the validated table, before the other parts' checks, the connections
and the build, so the scene's own connections, ``mount`` keys and ``[report]`` may name the
parts it adds."""


@dataclass(frozen=True)
class PartType:
    """One kind of scene part: its schemas and its hooks (module docstring)."""

    name: str
    description: str
    scene: dict[str, Field]
    build: Build
    stage: int
    parameters: dict[str, Field] | None = None
    references: tuple[str, ...] = ()
    """Keys of the table whose value, when given, must name another part of the scene."""
    check: Check | None = None
    report_key: str = ""
    """The ``[report]`` key this part type answers (``""``: none)."""
    report_field: Field | None = None
    report: Report | None = None
    outcome: Outcome | None = None
    parameter_choices: dict[str, Field] | None = None
    """Named choices of its parameter file (``str`` fields, ``{ value = "NAME", source = "..." }``,
    e.g. the coil's ``core_law``): kept apart from the quantities in ``parameters``."""
    expand: Expand | None = None
    """One scene part as several parts plus their connections (:data:`Expand`); the part itself
    stays in the scene (its ``build`` adds what the expanded parts do not)."""


def parameter_schema(variables: Iterable[Var]) -> dict[str, Field]:
    """The parameter-file schema of model variables: every ``Var`` not set by the scene
    becomes a required quantity in its unit, with its range check."""
    return {v.name: Field("quantity", v.unit, v.check) for v in variables if not v.scene}


COMMON = {
    "type": Field("str"),
    "parameters": Field("str", doc="the parameter set (a bundled name or a path to a .toml file)"),
    "params": Field("table", required=False, default={}, doc="overrides of parameter-set values"),
}
"""The keys every part type with a parameter set shares."""


def unit_vector(source: str, key: str, raw: Any) -> np.ndarray:
    """``raw`` normalised to length 1; a zero vector is an input error."""
    vec = np.asarray(raw, dtype=float)
    norm = float(np.linalg.norm(vec))
    if norm == 0.0:
        raise InputError(source, key, "expected a non-zero axis vector")
    return vec / norm


def check_reference(source: str, key: str, ref: str, parts: dict[str, dict[str, Any]]) -> None:
    """``ref`` names a part of the scene."""
    if ref not in parts:
        raise InputError(source, key, f"unknown part '{ref}' (parts: {', '.join(parts)})")


def series(data: np.ndarray, unit: str, long_name: str) -> tuple[tuple[str, ...], np.ndarray, dict[str, str]]:
    """A recorded output (``(time, size)`` array) as a dataset variable: ``(time, xyz)`` for
    3-vectors, ``(time,)`` for scalars, ``(time, nK)`` otherwise; with ``units`` and ``long_name``."""
    if data.shape[1] == 3:
        return ("time", "xyz"), data, {"units": unit, "long_name": long_name}
    if data.shape[1] == 1:
        return ("time",), data[:, 0], {"units": unit, "long_name": long_name}
    return ("time", f"n{data.shape[1]}"), data, {"units": unit, "long_name": long_name}


def resolve_parameters(name_or_path: str, source: str, key: str) -> Path:
    """A bundled parameter set (``models/parameters/NAME.toml``) or a path to a ``.toml`` file;
    ``source`` and ``key`` name where it was asked for (the one-line error)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" and path.exists():
        return path
    bundled = PARAMETERS_DIR / f"{name_or_path}.toml"
    if bundled.exists():
        return bundled
    known = ", ".join(sorted(p.stem for p in PARAMETERS_DIR.glob("*.toml")))
    raise InputError(
        source, key, f"unknown parameter set '{name_or_path}' (bundled: {known}, or a path to a .toml file)"
    )
