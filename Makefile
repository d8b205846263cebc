# cosim developer entry points.  `make run` and `make test` are the README's two commands.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test lint bench fmus notebooks clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

## set up, build the FMUs, run the guidance scene, write out/guidance.h5 and out/guidance.png
run: $(BIN)/.installed
	$(BIN)/cosim fmus build
	$(BIN)/cosim fmus validate
	$(BIN)/cosim run guidance --out out/guidance.h5

## set up and run the test suite
test: $(BIN)/.installed
	$(BIN)/python -m pytest

## ruff (lint + format check) and mypy on cosim/
lint: $(BIN)/.installed
	$(BIN)/ruff check cosim models tests benchmarks notebooks
	$(BIN)/ruff format --check cosim models tests benchmarks notebooks
	$(BIN)/mypy

## benchmarks (not timed tests): master vs plain FMPy loop vs CasADi, numerics, integrators, studies
bench: $(BIN)/.installed
	$(BIN)/python benchmarks/bench_guidance.py
	$(BIN)/python benchmarks/bench_numerics.py
	$(BIN)/python benchmarks/bench_integrators.py
	$(BIN)/python benchmarks/bench_study.py

## every notebooks/*.py in full mode: figures as PNG in $(FIGURES), executed notebooks in out/notebooks
FIGURES ?= out/figures
define RUN_NOTEBOOKS
import sys
from pathlib import Path
import jupytext, nbformat
from nbclient import NotebookClient
for src in map(Path, sys.argv[1:]):
    print("==", src, flush=True)
    nb = jupytext.read(src)
    NotebookClient(nb, kernel_name="python3", resources={"metadata": {"path": "."}}).execute()
    nbformat.write(nb, Path("out/notebooks") / (src.stem + ".ipynb"))
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if out.get("output_type") == "stream" and out.get("name") == "stdout":
                print(out["text"], end="")
endef
export RUN_NOTEBOOKS
notebooks: $(BIN)/.installed
	mkdir -p $(FIGURES) out/notebooks
	COSIM_NOTEBOOK_MODE=full COSIM_FIGURES=$(abspath $(FIGURES)) $(BIN)/python -c "$$RUN_NOTEBOOKS" notebooks/*.py
	@echo "figures: $(abspath $(FIGURES))"

fmus: $(BIN)/.installed
	$(BIN)/cosim fmus build

clean:
	rm -rf fmus/*.fmu fmus/*.json out
