# hosm_ros: `make demo` runs the default scenario, `make test` runs the tests. Each sets up
# what it needs in .venv first; set-up steps rerun only when their inputs change.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMPS := $(VENV)/.hosm
PIP    := $(BIN)/python -m pip install -q --disable-pip-version-check

# Each test run gets its own DDS domain; discovery stays on this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export FASTDDS_BUILTIN_TRANSPORTS ?= UDPv4

.PHONY: setup setup-test demo test bench clean

setup: $(STAMPS)/package

$(STAMPS)/deps: requirements.txt constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP) -r requirements.txt -c constraints.txt
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/test-deps: requirements-test.txt constraints.txt $(STAMPS)/deps
	$(PIP) -r requirements-test.txt -c constraints.txt
	@touch $@

$(STAMPS)/msgs: $(STAMPS)/deps $(wildcard msg_defs/CMakeLists.txt msg_defs/package.xml msg_defs/msg/*.msg msg_defs/srv/*.srv)
	tools/build_msgs.sh $(VENV)
	@touch $@

$(STAMPS)/package: $(STAMPS)/msgs setup.py setup.cfg package.xml tools/install_ament.py
	$(PIP) --no-deps --no-build-isolation -e .
	$(BIN)/python tools/install_ament.py
	@touch $@

setup-test: setup $(STAMPS)/test-deps

demo: setup
	$(BIN)/hosm launch motor_switching

# The integration tests one at a time (real nodes over DDS, timing on a 2-core machine), then
# the unit tests (no ROS, CPU-bound) on every core; the exit status fails if either failed.
# The colcon workspace test runs beside the other integration tests, its compilers at idle
# priority (they take only the CPU time the nodes leave, about 150 s of it), its output
# printed after theirs.
COLCON_TEST := test/integration/test_colcon_workspace.py
test: setup-test
	@colcon=$$(mktemp -d); \
	HOSM_BUILD_BESIDE_TESTS=1 $(BIN)/python -m pytest -p no:cacheprovider --basetemp "$$colcon/tmp" \
	    $(COLCON_TEST) > "$$colcon/log" 2>&1 & \
	pid=$$!; \
	$(BIN)/python -m pytest test/integration --ignore=$(COLCON_TEST); integration=$$?; \
	wait $$pid; workspace=$$?; cat "$$colcon/log"; rm -rf "$$colcon"; \
	$(BIN)/python -m pytest -n auto test/unit; unit=$$?; \
	exit $$(( integration || workspace || unit ))

bench: setup
	$(PIP) -r bench/requirements.txt -c constraints.txt
	$(BIN)/python bench/bench_sweep.py
	$(BIN)/python bench/bench_lockstep.py
	$(BIN)/python bench/bench_laws.py
	$(BIN)/python bench/bench_plants.py

clean:
	rm -rf $(VENV) build bags .pytest_cache
