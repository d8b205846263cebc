"""The package's layers (docs/architecture.md, "Layers"): every import goes down, never up.

Each subpackage (or top-level module) of ``cosim`` has a rank; a module may import from its
own subpackage and from lower ranks only.  Imports inside functions count too; imports under
``if TYPE_CHECKING:`` (annotations only) do not.
"""

from __future__ import annotations

import ast
from pathlib import Path

import cosim

LAYERS = [
    ("errors",),
    ("core",),
    ("units",),
    ("master",),
    ("parts",),
    ("config",),
    ("assembly",),
    ("analysis", "schedule", "export"),
    ("api",),
    ("verification", "study"),
    ("design",),
    ("cli",),
    ("__init__", "__main__"),
]
RANK = {name: k for k, names in enumerate(LAYERS) for name in names}
PACKAGE = Path(cosim.__file__).parent


def _layer(path: Path) -> str:
    rel = path.relative_to(PACKAGE)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _type_checking_nodes(tree: ast.Module) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for n in ast.walk(node)}
    return skip


def _imported_layers(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    skip = _type_checking_nodes(tree)
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = node.module.split(".")
            if names[0] != "cosim":
                continue
            if len(names) > 1:
                out.append((node.lineno, names[1]))
            else:  # from cosim import x
                out += [(node.lineno, alias.name) for alias in node.names if alias.name in RANK]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                names = alias.name.split(".")
                if names[0] == "cosim" and len(names) > 1:
                    out.append((node.lineno, names[1]))
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            out.append((node.lineno, "<relative>"))
    return out


def test_every_module_belongs_to_a_layer() -> None:
    layers = {_layer(p) for p in PACKAGE.rglob("*.py")}
    assert layers <= set(RANK), f"modules outside the declared layers: {sorted(layers - set(RANK))}"


def test_imports_only_go_down() -> None:
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        src = _layer(path)
        for line, dst in _imported_layers(path):
            if dst == "<relative>":
                upward.append(f"{path.relative_to(PACKAGE)}:{line}: relative import (use cosim.X)")
            elif dst != src and RANK.get(dst, -1) > RANK[src]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line}: {src} imports {dst}")
    assert not upward, "imports against the layers:\n" + "\n".join(upward)


def test_every_subpackage_is_in_the_distribution() -> None:
    """``pyproject.toml`` lists its packages explicitly: a new subpackage must be listed there,
    or a wheel (a non-editable install) ships without it."""
    import tomllib

    listed = set(
        tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {".".join(("cosim", *p.parent.relative_to(PACKAGE).parts)) for p in PACKAGE.rglob("__init__.py")}
    assert found <= listed, f"subpackages missing from pyproject.toml: {sorted(found - listed)}"
