# hierplan: `make demo` runs the main job, `make test` the whole test suite.
# Both create the virtualenv .venv in the checkout on first use (python3 -m venv, then
# pip install -e ".[dev]"); the install is redone only when pyproject.toml changes.

PYTHON ?= python3
VENV ?= .venv
OUT ?= out
SCENARIO ?= models/tumble.yaml

BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LINTED := $(wildcard hierplan tests benchmarks examples)

.PHONY: help venv demo test lint bench clean

help:
	@echo "make demo   validate, draw, plan and check $(SCENARIO) into $(OUT)/"
	@echo "make test   run the whole test suite (tests/ and the doctests of hierplan/)"
	@echo "make lint   ruff check and format check"
	@echo "make bench  collision micro-benchmark"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV) || { rm -rf $(VENV); \
	  echo "error: \"$(PYTHON) -m venv\" failed; on Debian install python3-venv" >&2; exit 1; }

$(STAMP): pyproject.toml | $(BIN)/python
	@echo "installing hierplan and its dependencies into $(VENV) (once; about a minute)"
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e ".[dev]"
	touch $@

venv: $(STAMP)

# The main job. Later stages append their commands here (plan, simulate, ...).
demo: $(STAMP)
	$(BIN)/hierplan validate $(SCENARIO)
	$(BIN)/hierplan show $(SCENARIO) --out $(OUT)
	$(BIN)/hierplan plan $(SCENARIO) --out $(OUT)
	$(BIN)/hierplan check $(SCENARIO) $(OUT)/plan.json

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 tests --doctest-modules hierplan

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_collision.py

clean:
	rm -rf $(OUT) .pytest_cache .hypothesis
