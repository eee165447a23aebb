# Two commands for a newcomer: `make demo` and `make test`. Both set the machine up first if needed.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup demo test test-fast lint clean-runs

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) scripts/demo.py

# The lint runs first: the rules in pyproject.toml [tool.ruff] are the ones the code meets.
lint: setup
	$(PY) -m ruff check .

test: lint
	$(PY) -m pytest

test-fast: lint
	$(PY) -m pytest -m "not slow"

clean-runs:
	rm -rf runs/
