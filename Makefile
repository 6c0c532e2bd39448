# Two commands on a fresh clone: `make demo` and `make test`. Both build what they need:
# the virtualenv (machine python3), the ROS 2 Jazzy wheels and Python dependencies, the
# project (editable) and the its_msgs interface package built into the venv. Stamps make a
# second run skip all of it; editing pyproject.toml/constraints.txt or any its_msgs file
# rebuilds what depends on it.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
DEPS_STAMP := $(VENV)/.its-deps
DEPS_LIST := build/dependencies.txt
MSGS_STAMP := $(VENV)/.its-msgs
MSGS_SOURCES := its_msgs/CMakeLists.txt its_msgs/package.xml \
	$(wildcard its_msgs/msg/*.msg its_msgs/srv/*.srv) tools/build-its-msgs
DEMO_OUT := out/demo
PY_SOURCES := its_sim_node its_analysis_node tests benchmarks

.PHONY: setup test demo bench clean FORCE
.DEFAULT_GOAL := test

# Rewritten only when the dependency lists change; its date then triggers the reinstall.
$(DEPS_LIST): FORCE
	@$(PYTHON) tools/deps-fingerprint $@

$(DEPS_STAMP): $(DEPS_LIST)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "setup: installing Python and ROS 2 Jazzy dependencies into $(VENV)"
	@$(PY) -m pip install -q -c constraints.txt -e '.[dev,msgs]'
	@touch $@

$(MSGS_STAMP): $(DEPS_STAMP) $(MSGS_SOURCES)
	@echo "setup: building its_msgs into $(VENV)"
	@tools/build-its-msgs $(VENV)
	@touch $@

setup: $(MSGS_STAMP)

test: setup
	$(VENV)/bin/ruff check --quiet $(PY_SOURCES)
	$(VENV)/bin/ruff format --check --quiet $(PY_SOURCES)
	$(PY) -m pytest -q

demo: setup
	$(VENV)/bin/its demo --out $(DEMO_OUT)

# Performance measurements, pinned to one core; tables and plots go to docs/benchmarks/.
bench: setup
	@$(PY) -m pip install -q -c constraints.txt -e '.[bench]'  # editable, like setup
	cd benchmarks && taskset -c 0 ../$(PY) run.py && taskset -c 0 ../$(PY) accuracy.py

clean:
	rm -rf $(VENV) build out
