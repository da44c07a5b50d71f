# `make demo` and `make test` create .venv on first use (Python >= 3.10, no JAX needed beforehand).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test bench lint

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

demo: $(VENV)/.installed
	$(BIN)/jaxctl demo

test: $(VENV)/.installed
	$(BIN)/python -m pytest -q --nbmake tests notebooks

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/simulate.py

lint: $(VENV)/.installed
	$(BIN)/ruff check jaxctl tests benchmarks
