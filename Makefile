# Each target bootstraps .venv by itself: a fresh machine needs only Python 3.11 and pip.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast bench lint clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) on PATH (or make PYTHON=python3)"; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,plots,campaign,bench]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/forceobs sweep

# the full suite; test-fast leaves out the tests marked slow (browser, whole demos, Dask, resume)
test: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest

test-fast: $(STAMP)
	OPENBLAS_NUM_THREADS=1 $(PY) -m pytest -m "not slow"

bench: $(STAMP)
	for f in benchmarks/*.py; do echo "== $$f"; OPENBLAS_NUM_THREADS=1 $(PY) $$f || exit 1; done

lint: $(STAMP)
	$(PY) -m pip install --quiet 'ruff>=0.4' 'mypy>=2.4'
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/mypy src/forceobs

clean:
	rm -rf $(VENV) build dist .pytest_cache
