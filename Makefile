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

.PHONY: help venv demo test chromium lint bench clean

help:
	@echo "make demo   validate, draw, plan, check and simulate $(SCENARIO) into $(OUT)/"
	@echo "make test   run the whole test suite (tests/ and the doctests of hierplan/);"
	@echo "            installs Debian's chromium first when missing (root only)"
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

# The main job: the plan, its independent check, its execution in the simulated plant, the
# two HTML recordings and the figures, all in $(OUT)/.
demo: $(STAMP)
	$(BIN)/hierplan validate $(SCENARIO)
	$(BIN)/hierplan show $(SCENARIO) --out $(OUT)
	$(BIN)/hierplan plan $(SCENARIO) --out $(OUT)
	$(BIN)/hierplan check $(SCENARIO) $(OUT)/plan.json --quiet
	$(BIN)/hierplan simulate $(SCENARIO) $(OUT)/plan.json --out $(OUT)
	@echo
	@echo "outputs in $(abspath $(OUT))/:"
	@echo "  plan.json        the plan (steps, contacts, forces)"
	@echo "  execution.json   the execution report (final error, contact states, forces)"
	@echo "  plan.html        the plan played back   (open in a browser)"
	@echo "  execution.html   the simulation replayed (open in a browser)"
	@echo "  keyframes.png    key frames of the plan; red arrows: pushing fingers"
	@echo "  trajectory.png   planned vs executed object trajectory"

test: $(STAMP) chromium
	$(BIN)/python -m pytest -n 2 tests --doctest-modules hierplan

# The HTML recordings are tested in a real headless browser. Debian's chromium is installed
# when missing (root on a Debian machine); otherwise that test is skipped and says why.
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    echo "installing Debian's chromium for the browser test (once)"; \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	        --no-install-recommends chromium; } >/dev/null 2>&1 || \
	      echo "warning: installing chromium failed; the headless-browser test will be skipped" >&2; \
	  else \
	    echo "warning: chromium is missing and cannot be installed here (needs root and" \
	      "apt-get: apt-get install -y --no-install-recommends chromium); the headless-browser" \
	      "test will be skipped" >&2; \
	  fi; }

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_collision.py

clean:
	rm -rf $(OUT) .pytest_cache .hypothesis
