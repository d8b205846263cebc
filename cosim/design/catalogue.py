"""The design catalogues (``models/catalogues/*.toml``): magnet grades, standard magnet sizes,
enamelled wire gauges and insulation classes, each value with its unit and every table with its
source (docs/design.md, "Catalogues").  Loaded and validated once; one-line errors name the file."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from cosim_models.winding import CATALOGUES_DIR

from cosim.core.quantities import UnitError, to_si
from cosim.core.schema import Field, quantity, validate
from cosim.errors import InputError

F = Field
GRADE = {
    "remanence_min": F("quantity", "T", "positive"),
    "remanence_max": F("quantity", "T", "positive"),
    "density": F("quantity", "kg/m3", "positive"),
    "source": F("str"),
}


@dataclass(frozen=True)
class Grade:
    """A magnet grade: remanence range [T] (a design uses the minimum), density [kg/m³], source."""

    name: str
    remanence_min: float
    remanence_max: float
    density: float
    source: str


@dataclass(frozen=True)
class Catalogues:
    grades: dict[str, Grade]
    sizes: np.ndarray  # (n, 2) [m]: diameter, height
    sizes_source: str
    gauges: np.ndarray  # (n, 2) [m]: bare, overall diameter
    gauges_source: str
    classes: dict[str, float]  # [K]
    classes_source: str

    def overall_diameter(self, bare: Any) -> Any:
        """Overall (enamelled) diameter [m] of a wire of bare diameter ``bare`` [m]: the least-squares
        line through the gauge table (exact to about 3 µm on it; backend-neutral)."""
        slope, intercept = np.polyfit(self.gauges[:, 0], self.gauges[:, 1], 1)
        return float(slope) * bare + float(intercept)


def _read(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(str(path), "<file>", f"a readable TOML catalogue ({exc})") from None


def _pairs(path: Path, data: dict[str, Any], key: str) -> np.ndarray:
    rows = data.get(key)
    if not isinstance(rows, list) or not rows or not all(isinstance(r, list) and len(r) == 2 for r in rows):
        raise InputError(str(path), key, "a list of [a, b] number pairs")
    try:
        return np.array([[to_si(float(x), str(data.get("unit", "")), "m") for x in r] for r in rows])
    except (UnitError, TypeError, ValueError) as exc:
        raise InputError(str(path), "unit", f"a length unit for the pairs ({exc})") from None


@cache
def load(directory: Path = CATALOGUES_DIR) -> Catalogues:
    """Every catalogue in ``directory`` (default: the bundled ``models/catalogues``)."""
    grades_path = directory / "magnet_grades.toml"
    raw = _read(grades_path)
    grades = {}
    for name, table in raw.get("grades", {}).items():
        g = validate(str(grades_path), f"grades.{name}", table, GRADE)
        if g["remanence_max"] < g["remanence_min"]:
            raise InputError(str(grades_path), f"grades.{name}.remanence_max", "at least remanence_min")
        grades[name] = Grade(name, g["remanence_min"], g["remanence_max"], g["density"], g["source"])
    sizes_path, gauges_path = directory / "magnet_sizes.toml", directory / "wire_gauges.toml"
    sizes_raw, gauges_raw = _read(sizes_path), _read(gauges_path)
    classes_path = directory / "insulation_classes.toml"
    classes_raw = _read(classes_path)
    classes = {
        name: quantity(str(classes_path), f"classes.{name}", F("quantity", "K", "positive"), q)
        for name, q in classes_raw.get("classes", {}).items()
    }
    return Catalogues(
        grades=grades,
        sizes=_pairs(sizes_path, sizes_raw, "sizes"),
        sizes_source=str(sizes_raw.get("source", "")),
        gauges=_pairs(gauges_path, gauges_raw, "gauges"),
        gauges_source=str(gauges_raw.get("source", "")),
        classes=classes,
        classes_source=str(classes_raw.get("source", "")),
    )
