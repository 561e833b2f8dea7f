# fleet: `make run` sets up and runs a local fleet; `make test` sets up and runs the tests.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
CORE    := $(VENV)/.core
BYTES   := $(VENV)/.compiled
ARGS    ?=
# pytest-xdist workers for `make test` (the long tests start first: tests/conftest.py); JOBS=0 runs in one process
JOBS    ?= 2
# setuptools warns on every editable install that the checkout's fleet/ folder shares the
# package's name; the editable finder maps every fleet.* subpackage to its folder, so imports
# from the checkout's root resolve the same (tests/test_layout.py runs one): silenced here only
PIP     := PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet --no-compile
# the project's own folders (each top-level one: the packages, tests, scripts, examples), compiled before the tests
SRC     := $(filter-out $(VENV)/ site/ runs/ build/,$(wildcard */))
# numpy releases beside the venv's own, for tests/portable (the oldest pyproject allows, and 2.0)
PORTABLE_NUMPY ?= 1.26.4 2.0.2

.PHONY: help venv browser run test test-fast lint format bench docs clean

help:            ## list the targets
	@grep -E '^[a-z-]+:.*##' $(MAKEFILE_LIST) | sed 's/:.*##/\t/'

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(PIP) --upgrade pip

# the core alone (the fleet and its dashboard): what `make run` needs
$(CORE): pyproject.toml | $(BIN)/python
	$(PIP) -e .
	@touch $(CORE)

# the core and every extra the tests use
$(STAMP): pyproject.toml | $(BIN)/python
	$(PIP) -e '.[test,plots,rl,record,video,cluster,docs,fast]'
	@for v in $(PORTABLE_NUMPY); do [ -d $(VENV)/numpy/$$v/numpy ] || $(BIN)/python -m pip install --quiet \
	  --target $(VENV)/numpy/$$v numpy==$$v || echo "make: numpy $$v not installed: tests/portable will skip it"; done
	@touch $(STAMP)

# the venv's code compiled once: pip installs with --no-compile and CI's environment forbids writing
# bytecode (PYTHONDONTWRITEBYTECODE=1), so otherwise each of the suite's thousands of process starts
# compiles all it imports again (reading compiled files is still allowed: docs/performance.md, "Process start")
$(BYTES): $(STAMP)
	@$(BIN)/python -m compileall -q -j 0 $(VENV) >/dev/null \
	  || echo "make: some of the venv's files did not compile (each compiles again when imported)"
	@touch $(BYTES)

venv: $(BYTES)   ## create .venv and install fleet with its test extras

run: $(CORE)     ## run a local fleet (25 agents, 250 obstacles, 60 simulated s); ARGS="..." adds options
	$(BIN)/fleet run --duration 60 $(ARGS)

browser:         ## Debian's chromium for the dashboard's browser tests (installed if missing and apt-get can)
	@command -v chromium >/dev/null 2>&1 || { command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ] \
	  && (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "make: chromium not installed: the browser tests will skip"; }

test: $(BYTES) browser  ## run the whole test suite on JOBS=2 workers (progress; failures as they happen and at the end)
	@$(BIN)/python -m compileall -q -j 0 $(SRC) >/dev/null || true
	$(BIN)/python -m pytest -n $(JOBS) $(ARGS)

test-fast: $(BYTES)  ## the unit tests only, on JOBS workers: no processes, no long runs (under a minute)
	@$(BIN)/python -m compileall -q -j 0 $(SRC) >/dev/null || true
	$(BIN)/python -m pytest -n $(JOBS) -m "not slow and not process" --ignore=tests/integration $(ARGS)

lint: $(STAMP)   ## ruff: style (lines of at most 110), the import bans (zenoh only in process modules), the layout
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP) ## lay the code out with the formatter (ruff format), then fix what ruff check can
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(STAMP)  ## benchmarks that print figures (not tests), beside the peers they compare with
	$(PIP) -e '.[test,plots,rl,record,video,fast,peers]'
	@$(BIN)/python -c "import torch" 2>/dev/null && $(PIP) -e '.[vmas]' \
	  || echo "make: VMAS left out of the bench (it needs PyTorch: install its CPU build, then make bench)"
	$(BIN)/fleet bench $(ARGS)

docs: $(STAMP)   ## the documentation site into site/ (strict: a broken link or reference fails it)
	$(BIN)/python scripts/build_docs.py

clean:           ## remove the virtualenv and run outputs
	rm -rf $(VENV) runs .pytest_cache site
