# uavrelay — every target that needs the Python environment creates it first.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed
SCENARIO ?= scenarios/paper_scenario1.toml
# containers (issue 7): one image for every process, built without a registry from a Debian rootfs
IMAGE    ?= uavrelay:latest
OWN_BASE  = uavrelay-base:bookworm
BASE     ?= $(OWN_BASE)
ROOTFS    = build/base/rootfs.tar
WHEELS    = build/wheelhouse
WHEEL_TAGS = --only-binary=:all: --python-version 3.11 --implementation cp --abi cp311 \
	$(foreach p,manylinux_2_36 manylinux_2_28 manylinux_2_27 manylinux_2_17 manylinux2014 linux,--platform $(p)_x86_64)
COMPOSE  ?= $(shell docker compose version >/dev/null 2>&1 && echo "docker compose" || echo docker-compose)
export UAVRELAY_SPEED ?= 1
export UAVRELAY_RUNS ?= $(CURDIR)/runs
# scenario 1 runs the committed docker-compose.yml; any other SCENARIO a generated one under build/
UP_FILE   = $(if $(filter scenarios/paper_scenario1.toml,$(SCENARIO)),docker-compose.yml,build/compose/$(basename $(notdir $(SCENARIO))).yml)
UP        = $(COMPOSE) -p uavrelay -f $(UP_FILE)

.PHONY: help setup test run creds view bench bench-long bench-corpus bench-heldout bound report lint golden clean wheelhouse image compose up test-compose test-mesh test-m32

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-12s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install the project (idempotent)

# Two parts: the tests that may share the two cores in parallel (pytest-xdist, a module per worker),
# then the `serial` ones alone (wall-clock runs, the CPU hog). TEST_WORKERS=0 runs the first part in-process.
TEST_WORKERS ?= 2
test: $(STAMP)  ## run the test suite (the parallel part, then the serial one)
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --durations=15 -m "not compose and not serial"
	$(PY) -m pytest -q --durations=10 -m "serial and not compose"

run: $(STAMP)  ## run paper scenario 1 as local processes (runs/<name>-<time>/)
	$(VENV)/bin/uavrelay run $(SCENARIO)

creds: $(STAMP)  ## make SCENARIO's credentials and router ACL in creds/ (never committed; docs/security.md)
	$(VENV)/bin/uavrelay creds $(SCENARIO) --out creds

view: $(STAMP)  ## open the newest run's recording (runs/*/recording.rrd) in the Rerun viewer
	@last=$$(ls -td runs/*/ 2>/dev/null | head -n 1); \
	if [ -z "$$last" ]; then echo "no run in runs/: make run first" >&2; exit 1; fi; \
	$(VENV)/bin/uavrelay view "$$last"

BENCHES ?= agreement propagation mpc topology planner run service scale

bench: $(STAMP)  ## run every benchmark, writing docs/results/<name>.json (BENCHES=... for some)
	@for b in $(BENCHES); do echo "bench $$b" >&2; \
	  $(VENV)/bin/uavrelay bench $$b --json --out docs/results/$$b.json >/dev/null || exit 1; done

bench-long: $(STAMP)  ## the 32-UAV corpus scenario for 300 s, lockstep and realtime x1: docs/results/scale_long.json
	$(VENV)/bin/uavrelay bench scale --long --json --out docs/results/scale_long.json >/dev/null

bound: $(STAMP)  ## placement bound of the scenario corpus: docs/results/bound.json and docs/corpus.md
	$(VENV)/bin/uavrelay bound --corpus --out docs/results/bound.json --markdown docs/corpus.md

bench-corpus: $(STAMP)  ## planner and service over the scenario corpus (the service sweep: two runs at once, about an hour): docs/results/*_corpus.json
	$(VENV)/bin/uavrelay bound --corpus --out docs/results/bound.json --markdown docs/corpus.md >/dev/null
	$(VENV)/bin/uavrelay bench planner --corpus --json --out docs/results/planner_corpus.json >/dev/null
	$(VENV)/bin/uavrelay bench service --corpus --json --runs 5 --first-seed 6 --jobs 2 --out docs/results/service_corpus.json >/dev/null

bench-heldout: $(STAMP)  ## bound, planner and service over the held-out scenarios, never tuned on (two runs at once, about 25 minutes): docs/heldout.md, docs/results/*_heldout.json
	$(VENV)/bin/uavrelay bound --heldout --out docs/results/bound_heldout.json --markdown docs/heldout.md >/dev/null
	$(VENV)/bin/uavrelay bench planner --heldout --json --out docs/results/planner_heldout.json >/dev/null
	$(VENV)/bin/uavrelay bench service --heldout --json --runs 5 --jobs 2 --out docs/results/service_heldout.json >/dev/null

report: $(STAMP)  ## write docs/results.md from docs/results/*.json
	$(VENV)/bin/uavrelay report --results docs/results --out docs/results.md

lint: $(STAMP)  ## ruff + mypy
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

golden: $(STAMP)  ## regenerate golden data from the real SPLAT! (needs /usr/bin/splat)
	$(PY) -m splat.golden --out tests/golden

$(WHEELS)/.done: pyproject.toml constraints.txt $(STAMP)
	rm -rf $(WHEELS) && mkdir -p $(WHEELS)
	$(PY) -c 'import tomllib; print("\n".join(tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]))' \
		> $(WHEELS)/requirements.txt
	cp constraints.txt $(WHEELS)/constraints.txt
	$(PY) -m pip download --quiet --dest $(WHEELS) $(WHEEL_TAGS) -r $(WHEELS)/requirements.txt -c constraints.txt
	touch $@

wheelhouse: $(WHEELS)/.done  ## download the image's Python wheels (CPython 3.11, manylinux x86_64) into build/wheelhouse

$(ROOTFS):
	sh docker/rootfs.sh $@

# The base image carries a label with the hash of the two files that make it, so a fresh clone on a
# machine that already has that image (CI) uses it instead of building the rootfs again.
BASE_HASH = $(shell cat docker/rootfs.sh docker/base.Dockerfile | sha256sum | cut -c1-16)

build/base/.image: $(ROOTFS) docker/base.Dockerfile
	docker build --network none -q --label uavrelay.base=$(BASE_HASH) -t $(OWN_BASE) -f docker/base.Dockerfile build/base
	touch $@

image: $(WHEELS)/.done  ## build the project image (uavrelay:latest) with no registry and no network in the build
	@if [ "$(BASE)" = "$(OWN_BASE)" ]; then \
	  have=$$(docker image inspect -f '{{index .Config.Labels "uavrelay.base"}}' $(OWN_BASE) 2>/dev/null); \
	  if [ "$$have" = "$(BASE_HASH)" ]; then echo "$(OWN_BASE) is current (uavrelay.base=$$have)"; \
	  else rm -f build/base/.image; $(MAKE) --no-print-directory build/base/.image; fi; fi
	docker build --network none --build-arg BASE=$(BASE) -t $(IMAGE) .

compose: $(STAMP)  ## write docker-compose.yml for SCENARIO (uavrelay compose)
	$(VENV)/bin/uavrelay compose $(SCENARIO)

up: image  ## run SCENARIO (paper scenario 1) in containers at UAVRELAY_SPEED (1 = wall clock): runs/<run>/
	@if [ "$(UP_FILE)" != docker-compose.yml ]; then mkdir -p $(dir $(UP_FILE)) && \
	  $(VENV)/bin/uavrelay compose $(SCENARIO) --out $(UP_FILE); fi
	@name=$(basename $(notdir $(SCENARIO))); run=$${UAVRELAY_RUN:-$$name-$$(date +%Y%m%d-%H%M%S)}; \
	echo "run $$run at speed $$UAVRELAY_SPEED: $$UAVRELAY_RUNS/$$run/"; \
	UAVRELAY_RUN=$$run $(UP) up; status=$$?; \
	if [ $$status = 0 ]; then UAVRELAY_RUN=$$run $(UP) run --rm --no-deps world \
	  python -m uavrelay.tools.cli figures /runs/$$run --scenario /scenarios/$(notdir $(SCENARIO)) >/dev/null; fi; \
	UAVRELAY_RUN=$$run $(UP) ps; UAVRELAY_RUN=$$run $(UP) down --remove-orphans >/dev/null 2>&1; \
	d=$$UAVRELAY_RUNS/$$run; echo "$$d/summary.json, $$d/figures/; recording: uavrelay view $$d"; \
	exit $$status

test-compose: $(STAMP)  ## build the image, run scenario 1 in containers: an agent killed, network faults (docs/faults.md), two hosts (docs/mesh.md)
	@if docker info >/dev/null 2>&1; then $(MAKE) --no-print-directory image; fi
	UAVRELAY_IMAGE=$(IMAGE) $(PY) -m pytest -m compose -v -s tests/test_compose.py tests/test_compose_faults.py \
	  tests/test_compose_mesh.py::test_killing_an_agent_on_the_far_host_fails_over_across_the_mesh

test-mesh: $(STAMP)  ## both two-host compose tests: a far agent killed; the far router killed and started again (docs/mesh.md)
	@if docker info >/dev/null 2>&1; then $(MAKE) --no-print-directory image; fi
	UAVRELAY_IMAGE=$(IMAGE) $(PY) -m pytest -m compose -v -s tests/test_compose_mesh.py

test-m32: $(STAMP)  ## 32 agent containers over two hosts, three killed at once (M32_SPEED, M32_DURATION_S; docs/mesh.md)
	@if docker info >/dev/null 2>&1; then $(MAKE) --no-print-directory image; fi
	UAVRELAY_IMAGE=$(IMAGE) $(PY) -m pytest -m compose -v -s tests/test_compose_m32.py

clean:  ## remove the environment and caches
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
