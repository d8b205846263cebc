"""Every notebook in ``notebooks/`` runs end to end in quick mode (notebooks/README.md).

The notebooks are jupytext "percent" files; each is converted with
``jupytext.read`` and executed by nbclient in a fresh ``python3`` kernel, from
the repository root, with ``COSIM_NOTEBOOK_MODE=quick``.  A new notebook is
picked up by dropping a ``.py`` file into ``notebooks/``.

Besides "every cell ran without error", each notebook is held to the
conventions of ``notebooks/README.md``: its first code cell reads
``COSIM_NOTEBOOK_MODE``; text separates its code cells; it draws at least one
figure and every plotted axis is labelled with a unit in brackets; quick mode
writes no PNG files.  The figure check runs inside the kernel after the
notebook, with the non-interactive Agg backend so that the figures stay open.
"""

from __future__ import annotations

import json
from pathlib import Path

import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.py"))
CELL_TIMEOUT = 600  # [s] per cell: generous, a first run may build FMUs on a busy machine

pytestmark = pytest.mark.slow

# Runs in the notebook's kernel after its last cell; prints one JSON line.
FIGURE_CHECK = r"""
import json as _json
import matplotlib.pyplot as _plt

def _has_unit(label):
    return "[" in label and "]" in label

_problems, _axes = [], 0
for _num in _plt.get_fignums():
    for _ax in _plt.figure(_num).axes:
        if hasattr(_ax, "_colorbar"):  # a colorbar: its one label needs a unit
            _label = _ax.get_ylabel() or _ax.get_xlabel()
            if not _has_unit(_label):
                _problems.append(f"figure {_num}: colorbar label {_label!r}")
            continue
        if not _ax.has_data():
            continue
        _axes += 1
        _siblings = _ax.get_shared_x_axes().get_siblings(_ax)
        _xlabel = _ax.get_xlabel() or next((s.get_xlabel() for s in _siblings if s.get_xlabel()), "")
        _ylabel = _ax.get_ylabel()
        for _which, _label in (("x", _xlabel), ("y", _ylabel)):
            if not _has_unit(_label):
                _problems.append(f"figure {_num}, axes {_ax.get_title()!r}: {_which} label {_label!r}")
print(_json.dumps({"figures": len(_plt.get_fignums()), "axes": _axes, "problems": _problems}))
"""


def test_notebooks_are_found():
    assert len(NOTEBOOKS) >= 4, f"expected the notebooks in {ROOT / 'notebooks'}, found {NOTEBOOKS}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_in_quick_mode(path, tmp_path, monkeypatch):
    figures = tmp_path / "figures"
    monkeypatch.setenv("COSIM_NOTEBOOK_MODE", "quick")
    monkeypatch.setenv("COSIM_FIGURES", str(figures))
    monkeypatch.setenv("MPLBACKEND", "Agg")  # keeps figures open for the check (inline would close them)

    nb = jupytext.read(path)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, f"{path.name}: no code cells"
    assert "COSIM_NOTEBOOK_MODE" in code[0].source, f"{path.name}: the first code cell must set the run size"
    for prev, cell in zip(nb.cells, nb.cells[1:], strict=False):
        assert not (prev.cell_type == "code" and cell.cell_type == "code"), (
            f"{path.name}: two code cells without text between them:\n{cell.source[:200]}"
        )

    nb.cells.append(nbformat.v4.new_code_cell(FIGURE_CHECK))
    client = NotebookClient(
        nb, kernel_name="python3", timeout=CELL_TIMEOUT, resources={"metadata": {"path": str(ROOT)}}
    )
    client.execute()  # raises CellExecutionError naming the cell if any cell fails

    executed = [c for c in nb.cells if c.cell_type == "code"]
    errors = [o for c in executed for o in c.outputs if o.output_type == "error"]
    assert not errors, f"{path.name}: {[(e.ename, e.evalue) for e in errors]}"
    assert all(c.execution_count is not None for c in executed), f"{path.name}: a cell did not run"

    stdout = "".join(o.text for o in executed[-1].outputs if o.output_type == "stream" and o.name == "stdout")
    check = json.loads(stdout.strip().splitlines()[-1])
    assert check["figures"] >= 1 and check["axes"] >= 1, f"{path.name}: draws no figure"
    assert not check["problems"], f"{path.name}: axes without a unit label: {check['problems']}"
    assert not list(figures.glob("*.png")), f"{path.name}: quick mode wrote figures"
