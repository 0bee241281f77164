# Two-command quick start: `make demo` (the real-time half-wing demo) and `make test`
# (the whole suite); each bootstraps ./.venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo test test-fast bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

demo: $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	$(BIN)/ironbird demo --duration 20

test: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pytest -q

# the fast part (under a minute on a warm cache): no slow or real-clock tests
test-fast: $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[test]'
	$(BIN)/python -m pytest -q -m "not slow and not realtime"

bench: $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	$(BIN)/ironbird bench --plot bench.png

clean:
	rm -rf $(VENV) build src/*.egg-info
