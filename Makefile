# Two entry points; each does its own set-up on a fresh machine.
#   make demo   the whole pipeline on the demo profile, its ablations, then the report
#   make test   the test suite
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
DEVSTAMP:= $(VENV)/.installed-dev
export GIT_PYTHON_REFRESH := quiet

.PHONY: demo test setup setup-dev

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# torch first and pinned: an unpinned torch pulls a multi-GB CUDA build.
$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e .
	touch $@

$(DEVSTAMP): $(STAMP)
	$(BIN)/pip install -q -e '.[dev]'
	touch $@

setup: $(STAMP)
setup-dev: $(DEVSTAMP)

# The main DAG, then the two paper ablations (they reuse every shared upstream artifact),
# then the report with Tables 1, 3 and 4 filled from this run's artifacts.
demo: $(STAMP)
	$(BIN)/lucid run --profile demo
	$(BIN)/lucid ablate wm --profile demo
	$(BIN)/lucid ablate latent --profile demo
	$(BIN)/lucid report --profile demo

test: $(DEVSTAMP)
	$(BIN)/python -m pytest -q
