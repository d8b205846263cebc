# cosim developer entry points.  `make run` and `make test` are the README's two commands.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test test-fast lint bench fmus notebooks clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

# the linters (ruff, mypy) live in the `dev` extra: `make run` and `make test` do not need them
$(BIN)/.installed-dev: $(BIN)/.installed
	$(BIN)/python -m pip install --quiet -e '.[test,dev]'
	touch $@

## set up, build the FMUs, run the guidance scene, write out/guidance.h5 and out/guidance.png
run: $(BIN)/.installed
	$(BIN)/cosim fmus build
	$(BIN)/cosim fmus validate
	$(BIN)/cosim run guidance --out out/guidance.h5

## set up and run the test suite
test: $(BIN)/.installed
	$(BIN)/python -m pytest

## the unit tests only (tests/unit, under a minute)
test-fast: $(BIN)/.installed
	$(BIN)/python -m pytest tests/unit

## ruff (lint + format check) and mypy on cosim/ and models/ (installs the `dev` extra)
lint: $(BIN)/.installed-dev
	$(BIN)/ruff check cosim models tests benchmarks notebooks scripts
	$(BIN)/ruff format --check cosim models tests benchmarks notebooks scripts
	$(BIN)/mypy

## benchmarks (not timed tests): master vs plain FMPy loop vs CasADi, numerics, integrators, studies
bench: $(BIN)/.installed
	$(BIN)/python benchmarks/bench_guidance.py
	$(BIN)/python benchmarks/bench_numerics.py
	$(BIN)/python benchmarks/bench_integrators.py
	$(BIN)/python benchmarks/bench_study.py
	$(BIN)/python benchmarks/bench_ssp.py

## every notebooks/*.py in full mode (scripts/run_notebooks.py): figures as PNG in $(FIGURES), executed notebooks in out/notebooks
FIGURES ?= out/figures
notebooks: $(BIN)/.installed
	$(BIN)/python scripts/run_notebooks.py --mode full --figures $(FIGURES) --out out/notebooks notebooks/*.py

fmus: $(BIN)/.installed
	$(BIN)/cosim fmus build

clean:
	rm -rf fmus/*.fmu fmus/*.json out
