# EgoAERO: `make demo` sets everything up and runs the pipeline on the embedded demo; `make test` runs the tests.
# Root on a fresh Debian 12/13 machine: system packages are installed by scripts/setup_system.sh.
SHELL := /bin/bash
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.egoaero-installed

.PHONY: setup system params demo test clean

setup: $(STAMP)

system:
	bash scripts/setup_system.sh

$(STAMP): requirements.lock pyproject.toml scripts/setup_system.sh
	bash scripts/setup_system.sh
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --disable-pip-version-check -r requirements.lock
	$(BIN)/pip install -q --disable-pip-version-check --no-deps -e .
	touch $@

params: setup
	$(BIN)/python scripts/compose_params.py

demo: setup params
	PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/dvc repro
	@echo
	@echo "Results: runs/<sequence>/metrics.json (dvc metrics show), demo sequences in data/<sequence>/"
	@PATH=$(CURDIR)/$(BIN):$$PATH $(BIN)/dvc metrics show

test: setup
	$(BIN)/python -m pytest -q tests

clean:
	rm -rf runs data .dvc/tmp .dvc/cache
