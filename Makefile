# Two targets for a fresh machine (Python 3.11 with venv):
#   make demo   set up .venv and run the main job
#   make test   set up .venv and run the test suite
# and for development: make benchmark; make wheel-check (the wheel installed into a new venv, used from an empty folder)
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup demo test benchmark wheel-check clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(BIN)/isu demo --out out/demo

test: setup
	$(BIN)/python -m pytest -q -n auto

benchmark: setup
	$(BIN)/python benchmarks/run_all.py

wheel-check: setup
	bash .ci/wheel-check $(BIN)/python

clean:
	rm -rf $(VENV) runs out .pytest_cache build dist
