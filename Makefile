# Two-command quick start: `make demo` (the real-time half-wing demo) and `make test`
# (the whole suite); each bootstraps ./.venv.  CI (.ci/run) runs `make lint`, `make test` and
# `make test-lowest`; CONTRIBUTING.md has the rest.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# the second pass: every dependency at the lowest version pyproject.toml admits
LOWEST_VENV := .venv-lowest
LOWEST_BIN := $(LOWEST_VENV)/bin
LOWEST := .ci/constraints-lowest.txt
PYTEST_ARGS ?=

.PHONY: demo test test-fast test-lowest lint docs format typecheck check bench bench-memory clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(LOWEST_BIN)/python:
	$(PYTHON) -m venv $(LOWEST_VENV)

demo: $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	$(BIN)/ironbird demo --duration 20

# the whole suite on the newest releases that pyproject.toml admits
test: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

# the quick loop while editing (under a minute on a warm cache): no slow and no real-clock tests
test-fast: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pytest -q -m "not slow and not realtime" $(PYTEST_ARGS)

# the whole suite on the lowest versions (.ci/constraints-lowest.txt), in its own venv and Numba
# cache; without the fmu extra (fmpy needs numpy>=2.1.3): tests/fmu skip there; without tests/docs
# (the documented commands and the notebooks check the docs, which the newest pass runs)
test-lowest: $(LOWEST_BIN)/python
	$(LOWEST_BIN)/python -m pip install -q -c $(LOWEST) -e '.[campaign,measured,console,phm]' pytest pandas jsonschema villas-node selenium marionette-driver
	NUMBA_CACHE_DIR=$(CURDIR)/$(LOWEST_VENV)/numba-cache $(LOWEST_BIN)/python -m pytest -q --ignore=tests/docs $(PYTEST_ARGS)

# lint (ruff) and type check (mypy on the public API), configured in pyproject.toml
lint: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[lint]'
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

# the user guide and API reference (mkdocs.yml): docs/*.md, the docstrings (mkdocstrings), the
# tutorials; every warning (a broken link, a missing page, a bad docstring reference) is an error
docs: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[docs]'
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

typecheck: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[lint]'
	$(BIN)/mypy

# rewrite: safe autofixes, then the formatter
format: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[lint]'
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

check: lint docs test

bench: $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	$(BIN)/ironbird bench --plot bench.png

clean:
	rm -rf $(VENV) $(LOWEST_VENV) build site src/*.egg-info

# peak memory of a 1 h run recorded at 1 kHz and of 60 s at the full rate (GNU time: apt-get
# install time); a benchmark, not a test: docs/files.md has the figures
bench-memory: $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	$(BIN)/python benchmarks/long_run_memory.py
