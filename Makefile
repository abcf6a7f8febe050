# epc_ros: `make sim` and `make test` are all a fresh machine needs.
SHELL := /bin/bash
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
VENV := $(ROOT)/.venv
NP_VENV := $(ROOT)/.venv-np126
WITH_ENV := $(ROOT)/tools/with_env.sh
PYTEST_ARGS ?=

.PHONY: setup sim studio screenshots test test-parts test-main test-realtime test-np126 bench soak churn soak-start faults study scenarios msgs-package clean

setup:
	@bash $(ROOT)/tools/setup_env.sh

sim: setup
	$(WITH_ENV) $(VENV)/bin/epc-ros sim $(SIM_ARGS)

# The browser studio (README: The studio): prints the page's URL; Ctrl-C stops.
studio: setup
	$(WITH_ENV) $(VENV)/bin/epc-ros studio $(STUDIO_ARGS)

# README's studio screenshot(s), from a real studio graph and headless chromium (docs/).
screenshots: setup
	cd $(ROOT) && $(WITH_ENV) $(VENV)/bin/python $(ROOT)/tools/studio_screenshots.py $(SCREENSHOT_ARGS)

# Everything (lint is a test: test/packaging/test_lint.py) in the main venv, and test/core
# again under numpy 1.26 (what Ubuntu 24.04 ships). All parts run even if one fails.
# Every test not marked realtime (pure CPU, lockstep graph runs, in-process DDS: their results
# do not depend on load) runs on two pytest-xdist workers, a module outside test/core, test/bag
# and test/fuzz whole on one worker (test/conftest.py: its module fixture runs once). Beside
# them, from the start (tools/run_beside.sh), the other parts one after the other: the realtime
# tests (wall-clock rates and stop bounds, recorded timing, the fault campaign) one at a time,
# which mostly wait on the wall clock and hold their bounds with both cores busy (two busy
# loops), then test/core under numpy 1.26 on two workers. Both lanes end about together: the
# suite is CPU-bound, and a part left to run alone at the end would leave a core idle.
XDIST := -n 2 --dist loadgroup
# numpy 1.26 checks that the code runs on the numpy a Jazzy machine has (API, dtype promotion,
# linear algebra): every test/core test but the closed-loop runs of many seconds, which call
# the same functions as the short tests and would double the suite's CPU (issue 21).
NP126_SELECTION := -m "not long_closed_loop"
# The slowest tests of each part, printed at its end (where the suite's time goes: issue 21).
DURATIONS := --durations=15
PARALLEL_TESTS := -m "not realtime" test
SERIAL_TESTS := -m realtime test
SUBMAKE = $(MAKE) --no-print-directory $(foreach f,$(MAKEFILE_LIST),-f $(abspath $(f)))
TEST_PARTS := test-realtime test-np126
test: setup
	@bash $(ROOT)/tools/run_beside.sh "$(SUBMAKE) test-parts" "$(SUBMAKE) test-main"

# Every part runs; the exit status is non-zero when any part failed (test/packaging/test_make_status.py).
test-parts:
	@bash $(ROOT)/tools/run_parts.sh $(foreach part,$(TEST_PARTS),"$(SUBMAKE) $(part)")

# A part's pytest command ($(1)) with every part's exit rule: exit 5 (no test ran) is said, any
# failure exits 1.
run_pytest = status=0; $(1) || status=$$?; \
	[ $$status -ne 5 ] || echo "make test: FAILED: pytest ran no test (exit 5)." >&2; \
	[ $$status -eq 0 ] || status=1; exit $$status

test-main: setup
	@$(call run_pytest,$(WITH_ENV) $(VENV)/bin/python -m pytest $(XDIST) $(DURATIONS) $(PYTEST_ARGS) $(PARALLEL_TESTS))

test-realtime: setup
	@$(call run_pytest,$(WITH_ENV) $(VENV)/bin/python -m pytest $(DURATIONS) $(PYTEST_ARGS) $(SERIAL_TESTS))

test-np126: setup
	@if [ -d $(ROOT)/test/core ] && ls $(ROOT)/test/core/test_*.py >/dev/null 2>&1; then \
	  echo "== test/core under numpy $$($(NP_VENV)/bin/python -c 'import numpy; print(numpy.__version__)') =="; \
	  $(NP_VENV)/bin/python -m pytest $(XDIST) $(NP126_SELECTION) $(PYTEST_ARGS) test/core; \
	else echo "== test/core: no tests yet =="; fi

# Figures, not tests: bench/*.py one at a time (< 10 min), table in bench/results/latest.md.
bench: setup
	$(WITH_ENV) $(VENV)/bin/python $(ROOT)/bench/run_all.py $(BENCH_ARGS)

# Resident memory of every node over a 10-minute realtime run (not part of make bench).
soak: setup
	$(WITH_ENV) $(VENV)/bin/python $(ROOT)/bench/soak.py $(SOAK_ARGS)

# Lockstep start-ups in a row with no start retry (~15 s each; 200 by default, SOAK_START_ARGS=
# "--starts 20"): stalls counted in bench/results/soak_start.json (not part of make bench).
# Ordinary ROS tools joining a realtime graph (issue 18): stale faults and input ages over two
# 120 s runs (CHURN_ARGS="--duration 30 --joins 6" to try it short); bench/results/graph_churn.json.
churn: setup
	$(WITH_ENV) $(VENV)/bin/python $(ROOT)/bench/graph_churn.py $(CHURN_ARGS)

soak-start: setup
	$(WITH_ENV) $(VENV)/bin/python $(ROOT)/bench/soak_start.py $(SOAK_START_ARGS)

# Fault campaign (realtime graph runs, each fault repeated; ~6 min): faults/results.{md,json}
# and README's Safety figures. FAULTS_ARGS="--repeat 5" or "--only wheelchair".
faults: setup
	cd $(ROOT) && $(WITH_ENV) $(VENV)/bin/epc-ros faults --readme $(FAULTS_ARGS)

# Simulated 7-subject study (in process, two workers; < 10 min): studies/thesis_seven/report.md
study: setup
	cd $(ROOT) && $(WITH_ENV) $(VENV)/bin/epc-ros study config/studies/thesis_seven.yaml --out studies/thesis_seven $(STUDY_ARGS)

# Every bundled scenario once, lockstep (~10 min): verdict and peak 50 ms deceleration vs
# 1.1 x a_max in scenarios/results.{md,json} (committed). SCENARIOS_ARGS="--only NAME".
scenarios: setup
	cd $(ROOT) && $(WITH_ENV) $(VENV)/bin/epc-ros scenarios $(SCENARIOS_ARGS)

# On a ROS machine: make msgs-package WS=~/ws  (writes $(WS)/src/epc_ros_msgs; stdlib python3 only)
msgs-package:
	@test -n "$(WS)" || { echo "usage: make msgs-package WS=<colcon workspace>"; exit 2; }
	cd $(ROOT) && python3 -m epc_ros.tools.cli msgs-package "$(WS)/src/epc_ros_msgs"

clean:
	rm -rf $(VENV) $(NP_VENV) $(ROOT)/build $(ROOT)/install $(ROOT)/log $(ROOT)/*.egg-info \
	  $(ROOT)/.pytest_cache $(ROOT)/.ruff_cache
	find $(ROOT)/epc_ros $(ROOT)/test -name __pycache__ -type d -prune -exec rm -rf {} +
