# Two commands for a newcomer: `make demo` and `make test`. Both set the machine up first if needed.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: setup demo test test-fast clean-runs

setup:
	@bash scripts/setup.sh

demo: setup
	$(PY) scripts/demo.py

test: setup
	$(PY) -m pytest

test-fast: setup
	$(PY) -m pytest -m "not slow"

clean-runs:
	rm -rf runs/
