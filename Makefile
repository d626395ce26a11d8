# 3-RRR cell: set-up, build, test and run. `make test` and `make demo` work from a fresh clone.
# Every recipe runs in bash with tools/env.sh sourced (the venv, the ROS 2 prefix, the workspace).
SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := test

ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
ENV := cd $(ROOT) && . tools/env.sh
RUN := python tools/ros2run.py
# Extra pytest arguments for every suite, e.g. make test PYTEST_ARGS="-x -k roundtrip".
PYTEST_ARGS ?=

.PHONY: setup build test demo bench reproduce golden clean distclean

setup:
	bash tools/setup.sh

build: setup
	bash tools/build.sh

# The lint and type gates, then every package's src/<pkg>/test/ and the cross-package tests/, one
# pytest process each, side by side, tests/ with pytest-xdist workers, the real-time tests alone at
# the end (tools/run_tests.sh, docs/testing.md); pytest's "no tests collected" (exit 5) fails it.
test: build
	$(ENV) && bash tools/run_tests.sh $(PYTEST_ARGS)

# The demo scenario of the whole cell (butterfly path, harmonic disturbance, flrac_afc);
# results (bag, plots, table, animation.gif) in results/demo/. results/ holds products, not
# inputs: a re-run replaces the previous demo (overwrite:=true). See docs/architecture.md,
# "Executables contract".
# demo, reproduce and bench run in a DDS domain of their own (rrr3_bringup.isolation; a set
# ROS_DOMAIN_ID wins): two at once on one machine do not see each other (docs/processes.md).
demo: build
	$(ENV) && $(RUN) rrr3_bringup cell --ros-args -p scenario:=demo -p output_dir:=$(ROOT)/results/demo \
	    -p overwrite:=true -p animation:=true

# The paper's six runs (3 modes x 2 disturbances), recorded and reported into results/reproduction/;
# each run replaces its previous bag.
reproduce: build
	$(ENV) && $(RUN) rrr3_bringup reproduce --ros-args -p output_dir:=$(ROOT)/results/reproduction

# Regenerate tests/golden/*.json (the pinned metrics tests/test_golden.py checks) when a change of
# the numbers is meant; prints what changed (tools/regen_golden.py, docs/control.md).
golden: build
	$(ENV) && python tools/regen_golden.py

# Every bench/*.py into results/bench/bench.json, then the record docs/benchmarks.json and its page
# docs/benchmarks.md (tools/bench_report.py).
bench: build
	$(ENV) && shopt -s nullglob && files=(bench/*.py) && \
	if [ $${#files[@]} -eq 0 ]; then echo "make bench: no bench/*.py yet"; exit 0; fi && \
	rm -f results/bench/bench.json && \
	for f in "$${files[@]}"; do echo "== $$f"; python -m rrr3_bringup.isolation python "$$f"; done; \
	python tools/bench_report.py

clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log

distclean: clean
	rm -rf .venv
