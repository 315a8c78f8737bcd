# linewalk: two commands that work on a fresh machine with Python 3.11 and make.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# what is installed into $(VENV), one stamp per extra: make demo installs only the demo extra
# (the plots and the CSV trace), make test the test extra (everything the tests need)
DEMO_STAMP := $(VENV)/.installed-demo
STAMP := $(VENV)/.installed
LINT_STAMP := $(VENV)/.installed-dev
DOCS_STAMP := $(VENV)/.installed-docs
# the pinned versions every install takes (make lock regenerates them from $(VENV))
CONSTRAINTS := requirements/constraints.txt
PIP_INSTALL := $(PY) -m pip install --quiet -c $(CONSTRAINTS)

.PHONY: demo test test-fast lint docs lock fuzz bench figures broker broker-stop clean

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(DEMO_STAMP): pyproject.toml $(CONSTRAINTS) | $(VENV)/bin/python
	$(PIP_INSTALL) -e '.[demo]'
	touch $(DEMO_STAMP)

$(STAMP): pyproject.toml $(CONSTRAINTS) | $(VENV)/bin/python
	$(PIP_INSTALL) -e '.[test]'
	touch $(STAMP)

$(DOCS_STAMP): pyproject.toml $(CONSTRAINTS) | $(VENV)/bin/python
	$(PIP_INSTALL) -e '.[docs]'
	touch $(DOCS_STAMP)

$(LINT_STAMP): $(STAMP)
	$(PIP_INSTALL) -e '.[dev]'
	touch $(LINT_STAMP)

## style and types: ruff's rules and its formatter (pyproject.toml [tool.ruff]), mypy on src/
lint: $(LINT_STAMP)
	$(VENV)/bin/ruff check src tests benchmarks examples requirements
	$(VENV)/bin/ruff format --check src tests benchmarks examples requirements
	$(VENV)/bin/mypy

## the reference mission with every strategy the lean install runs, report written under out/
## (offline-optimum needs CasADi, the planning extra: after `make test`,
## `make demo DEMO_STRATEGIES=servo,baseline,paper,optimal,offline-optimum`)
DEMO_STRATEGIES ?= servo,baseline,paper,optimal
demo: $(DEMO_STAMP)
	$(VENV)/bin/linewalk compare examples/reference-114-119.toml --strategies $(DEMO_STRATEGIES) --out out/reference-114-119

## the whole test suite
test: $(STAMP)
	$(PY) -m pytest -q -n 2

## the fast part: every test not marked slow (pyproject.toml's markers)
test-fast: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

## the user guide and the API reference (mkdocs.yml) into build/site; a warning fails the build
docs: $(DOCS_STAMP)
	$(VENV)/bin/mkdocs build --strict

## the constraints file from the versions $(VENV) holds, filtered to pyproject.toml's dependency
## closure (an extra not installed is resolved by pip against them); to move a pin, upgrade it in
## $(VENV) (`$(PY) -m pip install -U NAME`), run the tests, then `make lock`
lock: | $(VENV)/bin/python
	$(PY) requirements/lock.py --out $(CONSTRAINTS)

## the long safety fuzz: hypothesis's random profile, then 500 generated cases of up to 30 spans;
## failing cases are written to build/fuzz-failures as missions `linewalk simulate` runs again
fuzz: $(STAMP)
	mkdir -p build/fuzz-failures
	HYPOTHESIS_PROFILE=fuzz LINEWALK_FUZZ_KEEP=build/fuzz-failures $(PY) -m pytest -q tests/running/test_safety_properties.py
	$(PY) benchmarks/safety_fuzz.py --cases 500 --keep build/fuzz-failures

bench: $(STAMP)
	$(PY) benchmarks/sim_speed.py

## regenerate the README's figures (docs/figures) from the reference mission and the RE 40 sheet
figures: $(STAMP)
	rm -rf build/figures
	$(VENV)/bin/linewalk compare examples/reference-114-119.toml --out build/figures/compare --no-progress
	$(VENV)/bin/linewalk derating --motor re40-148877 --out build/figures/derating
	$(VENV)/bin/linewalk heating --motor re40-148877 --out build/figures/heating
	mkdir -p docs/figures
	cp build/figures/compare/compare.png docs/figures/reference-compare.png
	for s in servo baseline paper; do cp build/figures/compare/$$s/temperatures.png docs/figures/reference-$$s-temperatures.png; done
	cp build/figures/derating/derating.png docs/figures/derating-re40-148877.png
	cp build/figures/heating/heating.png docs/figures/heating-re40-148877.png
	$(VENV)/bin/linewalk check examples/steep-spur.toml --out build/figures/spur || test $$? -eq 4
	cp build/figures/spur/check.png docs/figures/steep-spur-check.png

# the ground station's folder and its broker (`make broker BROKER_PORT=8884 ROBOTS="r1 r2"`)
GROUND_DIR ?= run/ground
BROKER_PORT ?= 8883
HTTP_PORT ?= 8443
ROBOTS ?= r1

## the ground station's folder $(GROUND_DIR) (CA, certificates, robot bundles, ground.toml) and
## Mosquitto with TLS on 127.0.0.1:$(BROKER_PORT), in the background (make broker-stop ends it)
broker: $(STAMP)
	$(VENV)/bin/linewalk ground init $(GROUND_DIR) $(foreach r,$(ROBOTS),--robot $(r)) \
	    --broker-port $(BROKER_PORT) --http-port $(HTTP_PORT)
	@if [ -f $(GROUND_DIR)/broker/mosquitto.pid ] && kill -0 $$(cat $(GROUND_DIR)/broker/mosquitto.pid) 2>/dev/null; then \
	    echo "Mosquitto already running (pid $$(cat $(GROUND_DIR)/broker/mosquitto.pid))"; \
	else \
	    mosquitto -c $(GROUND_DIR)/broker/mosquitto.conf -d && \
	    echo "Mosquitto (TLS) on 127.0.0.1:$(BROKER_PORT) in the background; log $(GROUND_DIR)/broker/mosquitto.log"; \
	fi

broker-stop:
	@if [ -f $(GROUND_DIR)/broker/mosquitto.pid ]; then kill $$(cat $(GROUND_DIR)/broker/mosquitto.pid) 2>/dev/null || true; rm -f $(GROUND_DIR)/broker/mosquitto.pid; fi

clean:
	rm -rf $(VENV) out build run
