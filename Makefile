# Two commands do everything on a fresh clone: `make run-robot` and `make test`.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LCM_SRC := $(wildcard lcmtypes/*.lcm)
TYPES_STAMP := build/.types
JAR := build/guide_dog_types.jar
SCENARIO ?= scenarios/paper_doorway/scenario.yaml
SEED ?= 0
ARGS ?=
LCM_URL ?= udpm://239.255.76.67:7667?ttl=0
# VIEW=1: watch the run in a browser (installs the `viewer` extra); MCAP=1: also write run.mcap.
VIEW ?=
MCAP ?=
VIEWER_STAMP := $(VENV)/.viewer-installed
RUN_FLAGS := $(if $(filter 1,$(VIEW)),--view) $(if $(filter 1,$(MCAP)),--mcap)
RUN_DEPS := $(TYPES_STAMP) $(if $(filter 1,$(VIEW)),$(VIEWER_STAMP))

.PHONY: venv viewer types test test-fast run-robot run-lockstep spy bench lint format clean

venv: $(STAMP)
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

viewer: $(VIEWER_STAMP)
$(VIEWER_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[dev,viewer]'
	touch $@

# Python modules for every type, and a jar of the types for lcm-spy.
types: $(TYPES_STAMP)
$(TYPES_STAMP): $(STAMP) $(LCM_SRC)
	rm -f lcmtypes/*_lcmt.py
	$(BIN)/lcm-gen -p --ppath lcmtypes $(LCM_SRC)
	rm -rf build/java && mkdir -p build/java
	$(BIN)/lcm-gen -j --jpath build/java $(LCM_SRC)
	javac -nowarn -cp $$($(PY) -m runtime.lcm_tools jar-path) -d build/java build/java/lcmtypes/*.java
	jar cf $(JAR) -C build/java .
	touch $@

test: $(TYPES_STAMP)
	$(BIN)/pytest -q

test-fast: $(TYPES_STAMP)
	$(BIN)/pytest -q -m "not slow"

run-robot: $(RUN_DEPS)
	$(PY) -m apps.launch --scenario $(SCENARIO) --seed $(SEED) $(RUN_FLAGS) $(ARGS)

run-lockstep: $(RUN_DEPS)
	$(PY) -m apps.run_lockstep --scenario $(SCENARIO) --seed $(SEED) $(RUN_FLAGS) $(ARGS)

spy: $(TYPES_STAMP)
	CLASSPATH=$(JAR):$$($(PY) -m runtime.lcm_tools jar-path) $(BIN)/lcm-spy --lcm-url='$(LCM_URL)'

bench: $(TYPES_STAMP)
	$(PY) -m bench.all

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

clean:
	rm -rf $(VENV) build lcmtypes/*_lcmt.py bench/out .pytest_cache .ruff_cache *.egg-info
