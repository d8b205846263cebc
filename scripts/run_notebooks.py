"""Execute the jupytext notebooks in ``notebooks/`` and keep their results.

``make notebooks`` calls this script.  Each notebook (a jupytext "percent"
``.py`` file) is converted with ``jupytext.read`` and executed by nbclient in a
fresh ``python3`` kernel whose working directory is the current directory (run
it from the repository root).  The kernel inherits ``COSIM_NOTEBOOK_MODE``
(``full`` unless ``--mode quick``) and ``COSIM_FIGURES`` (the absolute path of
``--figures``), so the notebooks write their figures as PNG files there.  The
executed notebook is written to ``--out`` as ``<stem>.ipynb`` and whatever its
cells printed to stdout is echoed.

Usage::

    python scripts/run_notebooks.py                      # every notebooks/*.py, full mode
    python scripts/run_notebooks.py notebooks/02_guidance.py --figures out/figures
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_notebook(src: Path, out_dir: Path) -> None:
    """Execute one jupytext notebook, write it to ``out_dir`` and echo its stdout."""
    import jupytext
    import nbformat
    from nbclient import NotebookClient

    print("==", src, flush=True)
    nb = jupytext.read(src)
    NotebookClient(nb, kernel_name="python3", resources={"metadata": {"path": "."}}).execute()
    nbformat.write(nb, out_dir / (src.stem + ".ipynb"))
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream" and out.get("name") == "stdout":
                print(out["text"], end="")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "notebooks",
        nargs="*",
        type=Path,
        help="jupytext .py notebooks to run (default: every notebooks/*.py, in name order)",
    )
    parser.add_argument(
        "--figures", type=Path, default=Path("out/figures"), help="directory for the PNG figures"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("out/notebooks"), help="directory for the executed .ipynb files"
    )
    parser.add_argument(
        "--mode", choices=("full", "quick"), default="full", help="COSIM_NOTEBOOK_MODE (default: full)"
    )
    args = parser.parse_args(argv)

    notebooks = args.notebooks or sorted((ROOT / "notebooks").glob("*.py"))
    args.figures.mkdir(parents=True, exist_ok=True)
    args.out.mkdir(parents=True, exist_ok=True)
    os.environ["COSIM_NOTEBOOK_MODE"] = args.mode
    os.environ["COSIM_FIGURES"] = str(args.figures.resolve())
    for src in notebooks:
        run_notebook(src, args.out)
    print(f"figures: {args.figures.resolve()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
