# `make demo` and `make test` create .venv on first use (Python >= 3.10, no JAX needed beforehand).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: demo test test-slow bench lint

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[dev]"
	touch $@

demo: $(VENV)/.installed
	$(BIN)/jaxctl demo

# Two pytest workers (one per core; a test file stays on one worker, so its compiled functions are
# shared). The notebooks run at small sizes under JAXCTL_QUICK (their committed outputs are the full
# runs). Docstring examples run in their own process, in JAX's default float32 (as a user runs them).
# Most of the suite's time is XLA compilation of small programs: LLVM's lowest optimisation level
# compiles them ~40 % faster (same IEEE arithmetic, slower machine code; benchmarks keep the default).
# The notebooks come first, so that the longest files do not all start at the end.
TEST_ENV := JAXCTL_QUICK=1 XLA_FLAGS="--xla_backend_optimization_level=0 $(XLA_FLAGS)"

test: $(VENV)/.installed
	$(TEST_ENV) $(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=25 --nbmake notebooks tests
	$(TEST_ENV) $(BIN)/python -m pytest -q -p no:cacheprovider --doctest-modules jaxctl

test-slow: $(VENV)/.installed
	JAXCTL_SLOW=1 $(BIN)/python -m pytest -q -m slow --nbmake notebooks tests

bench: $(VENV)/.installed
	$(BIN)/python benchmarks/simulate.py

lint: $(VENV)/.installed
	$(BIN)/ruff check jaxctl tests benchmarks
