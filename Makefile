# cosim developer entry points.  `make run` and `make test` are the README's two commands.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test lint bench fmus clean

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
	$(BIN)/ruff check cosim models tests benchmarks
	$(BIN)/ruff format --check cosim models tests benchmarks
	$(BIN)/mypy

## benchmarks (not timed tests): master vs plain FMPy loop vs CasADi
bench: $(BIN)/.installed
	$(BIN)/python benchmarks/bench_guidance.py

fmus: $(BIN)/.installed
	$(BIN)/cosim fmus build

clean:
	rm -rf fmus/*.fmu fmus/*.json out
