# `make test` and `make train` set up .venv on first use (torch pinned by constraints.txt), then run.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test test-fast train clean-data

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev,sweep]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

# the inner loop: everything but the end-to-end runs (under a minute)
test-fast: $(STAMP)
	$(PY) -m pytest -m "not slow"

train: $(STAMP)
	$(PY) -m terrain.train experiment=ours scene=GHC

clean-data:
	rm -rf data
