# fleet: `make run` sets up and runs a local fleet; `make test` sets up and runs the tests.
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
ARGS    ?=

.PHONY: help venv run test lint bench clean

help:            ## list the targets
	@grep -E '^[a-z]+:.*##' $(MAKEFILE_LIST) | sed 's/:.*##/\t/'

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,plots]'
	@touch $(STAMP)

venv: $(STAMP)   ## create .venv and install fleet with its test extras

run: $(STAMP)    ## run a local fleet (25 agents, 250 obstacles, 60 simulated s); ARGS="..." adds options
	$(BIN)/fleet run --duration 60 $(ARGS)

test: $(STAMP)   ## run the whole test suite
	$(BIN)/python -m pytest -q $(ARGS)

lint: $(STAMP)   ## ruff: style, and the import bans (zenoh only in process modules)
	$(BIN)/ruff check .

bench: $(STAMP)  ## benchmarks that print figures (not tests)
	$(BIN)/fleet bench $(ARGS)

clean:           ## remove the virtualenv and run outputs
	rm -rf $(VENV) runs .pytest_cache
