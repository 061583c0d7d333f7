# Lagrange Lab: one way to run each thing. Every target creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
HOST ?= 127.0.0.1
PORT ?= 8000

.PHONY: serve test test-fast bench install chromium nodejs postgresql clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null
	$(BIN)/pip install -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

## serve: set up and start the app on http://127.0.0.1:8000
serve: $(STAMP)
	$(BIN)/lagrangelab serve --host $(HOST) --port $(PORT)

## chromium: Debian's chromium for the browser tests (needs root/apt)
chromium:
	@command -v chromium >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq chromium)

## nodejs: Debian's node, the independent reference of the module bundle's ES semantics
## (tests/test_module_bundle.py; needs root/apt)
nodejs:
	@command -v node >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq nodejs)

## postgresql: Debian's PostgreSQL server binaries for the class-database tests (needs root/apt);
## the tests start a throw-away cluster of their own, never the system's
postgresql:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || command -v initdb >/dev/null 2>&1 || \
		(apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql)

## test: set up, lint (ruff), type-check (mypy), then the default run (browser and PostgreSQL tests
## included), then the slow numeric references (marker `reference`); both run, and it fails if either fails
test: $(STAMP) chromium nodejs postgresql
	$(BIN)/ruff check .
	$(BIN)/python -m mypy server/lagrangelab
	status=0; \
	$(BIN)/python -m pytest -q -m "not reference" || status=1; \
	$(BIN)/python -m pytest -q -m reference || status=1; \
	exit $$status

## test-fast: lint, then the suite without the slow, browser and reference tests
test-fast: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q -m "not slow and not browser and not reference"

## bench: the benchmarks (ratios against baselines run in the same process)
bench: $(STAMP)
	$(BIN)/pip install 'pin>=2.7' >/dev/null 2>&1 || true
	$(BIN)/python bench/derive.py
	$(BIN)/python bench/simulate.py
	$(BIN)/python bench/load.py
	$(BIN)/python bench/cold_start.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
