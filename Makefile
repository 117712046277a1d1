# Two entry points; each does its own set-up on a fresh machine.
#   make demo   the whole pipeline on the demo profile, its ablations, then the report
#   make test   the test suite
#   make lock   re-resolve requirements.lock after a dependency change in pyproject.toml
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
DEVSTAMP:= $(VENV)/.installed-dev
export GIT_PYTHON_REFRESH := quiet

.PHONY: demo test setup setup-dev lock lock-check mutate

# Every install goes through requirements.lock (exact versions of the whole environment, made
# by `make lock`), read as pip constraints; PIP_CONSTRAINT reaches the isolated build env too.
# torch first: an unpinned torch pulls a multi-GB CUDA build.
LOCK    := requirements.lock
PIPC    := PIP_CONSTRAINT=$(CURDIR)/$(LOCK) $(BIN)/pip install -q -c $(LOCK)

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q -c $(LOCK) --upgrade pip

$(STAMP): pyproject.toml setup.py $(LOCK) | $(BIN)/python
	$(PY) tools/lock.py --check
	$(PIPC) torch==2.13.0
	$(PIPC) -e .
	touch $@

$(DEVSTAMP): $(STAMP)
	$(PIPC) -e '.[dev]'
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

# Mutation testing of the equation modules ([tool.mutmut] in pyproject.toml); slow, not in CI.
# The score goes into docs/BENCHMARKS.md; `mutmut results` lists the survivors.
mutate: $(DEVSTAMP)
	cd $(CURDIR) && $(BIN)/mutmut run --max-children 2; $(BIN)/mutmut export-cicd-stats; cat mutants/mutmut-cicd-stats.json

# A fresh resolve of `.[dev]` (torch 2.13.0 CPU first) frozen into requirements.lock.
lock:
	$(PY) tools/lock.py

lock-check:
	$(PY) tools/lock.py --check

# The newest releases pyproject.toml allows, without the lock, in a fresh .venv-latest: how a
# maintainer sees the next break before a user does. Not part of CI; docs/BENCHMARKS.md
# ("Compatibility") records the last outcome. torch stays 2.13.0: installed first, it already
# satisfies `torch>=2.6,<3`, and a newer one from the registry would be a CUDA build.
LATEST  := .venv-latest
.PHONY: test-latest

test-latest:
	rm -rf $(LATEST)
	$(PY) -m venv $(LATEST)
	$(LATEST)/bin/pip install -q --upgrade pip
	$(LATEST)/bin/pip install -q torch==2.13.0
	$(LATEST)/bin/pip install -q -e '.[dev]'
	$(LATEST)/bin/pip freeze --exclude-editable > $(LATEST)/resolved.txt
	$(LATEST)/bin/lucid --version
	$(LATEST)/bin/python -m pytest -q
