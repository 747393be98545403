# uavrelay — every target that needs the Python environment creates it first.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed
SCENARIO ?= scenarios/paper_scenario1.toml

.PHONY: help setup test run view bench lint golden clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-8s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the project (idempotent)

test: $(STAMP)  ## run the test suite
	$(PY) -m pytest -q

run: $(STAMP)  ## run paper scenario 1 as local processes (runs/<name>-<time>/)
	$(VENV)/bin/uavrelay run $(SCENARIO)

view: $(STAMP)  ## open the newest run's recording (runs/*/recording.rrd) in the Rerun viewer
	@last=$$(ls -td runs/*/ 2>/dev/null | head -n 1); \
	if [ -z "$$last" ]; then echo "no run in runs/: make run first" >&2; exit 1; fi; \
	$(VENV)/bin/uavrelay view "$$last"

bench: $(STAMP)  ## run every benchmark (JSON lines on stdout)
	@for b in propagation mpc topology run; do $(VENV)/bin/uavrelay bench $$b --json; done

lint: $(STAMP)  ## ruff + mypy
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

golden: $(STAMP)  ## regenerate golden data from the real SPLAT! (needs /usr/bin/splat)
	$(PY) -m splat.golden --out tests/golden

clean:  ## remove the environment and caches
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
