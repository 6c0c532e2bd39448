# Two commands on a fresh clone: `make demo` and `make test`. Both build what they need:
# the virtualenv (machine python3), the ROS 2 Jazzy wheels and Python dependencies, the
# project (editable), the its_msgs interface package built into the venv and the compiled
# kernels. Stamps make a second run skip all of it; editing pyproject.toml/constraints.txt, any
# its_msgs file or the physics rebuilds what depends on it.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
DEPS_STAMP := $(VENV)/.its-deps
DEPS_LIST := build/dependencies.txt
MSGS_STAMP := $(VENV)/.its-msgs
MSGS_SOURCES := its_msgs/CMakeLists.txt its_msgs/package.xml \
	$(wildcard its_msgs/msg/*.msg its_msgs/srv/*.srv) tools/build-its-msgs
KERNELS_STAMP := build/.its-kernels
KERNEL_SOURCES := $(wildcard its_sim_node/physics/*.py)
WEB := its_analysis_node/ui/web
UI_BUNDLE := $(WEB)/dist/its.js
UI_SOURCES := $(WEB)/package.json $(WEB)/package-lock.json $(wildcard $(WEB)/src/*.js)
BROWSER := /usr/bin/chromium
NFT := /usr/sbin/nft
DEMO_OUT := out/demo
PY_SOURCES := its_sim_node its_analysis_node tests benchmarks

.PHONY: setup test demo bench clean FORCE
.DEFAULT_GOAL := test

# Rewritten only when the dependency lists change; its date then triggers the reinstall.
$(DEPS_LIST): FORCE
	@$(PYTHON) tools/deps-fingerprint $@

# Bytecode is written by the first process that imports a module, for every recipe here: where
# PYTHONDONTWRITEBYTECODE is set (as in CI), every process would compile every module it imports
# (a simulation node took 3.4 s to import instead of 1.2). Compiling only what is imported, once,
# instead of the whole environment at install (uv's --compile-bytecode: 20 s of the 24 s install,
# most of it for modules nothing here imports).
unexport PYTHONDONTWRITEBYTECODE

# uv installs the pinned set (constraints.txt pins uv too) in a sixth of pip's time.
$(DEPS_STAMP): $(DEPS_LIST)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "setup: installing Python and ROS 2 Jazzy dependencies into $(VENV)"
	@$(PY) -m pip install -q -c constraints.txt uv
	@$(VENV)/bin/uv pip install -q --python $(PY) -c constraints.txt -e '.[dev,msgs]'
	@touch $@

$(MSGS_STAMP): $(DEPS_STAMP) $(MSGS_SOURCES)
	@echo "setup: building its_msgs into $(VENV)"
	@tools/build-its-msgs $(VENV)
	@touch $@

# The step's compiled kernels, into numba's cache (physics/warmup.py; the cache is the machine's,
# so a clone of a commit compiled before loads them: physics/kernel_cache.py), by two processes
# sharing the work, before anything steps: otherwise every process that needs a kernel before
# the first has cached it compiles it again, inside its first step.
$(KERNELS_STAMP): $(DEPS_STAMP) $(KERNEL_SOURCES)
	@echo "setup: compiling the simulation's kernels"
	@mkdir -p $(@D)
	@$(PY) -m its_sim_node.physics.warmup --part 1/2 & first=$$!; \
	  $(PY) -m its_sim_node.physics.warmup --part 2/2 && wait $$first
	@touch $@

# The interaction page: its JavaScript dependencies exactly as package-lock.json pins them (from
# the npm registry at set-up, never a CDN at run time), bundled into one script.
$(UI_BUNDLE): $(UI_SOURCES)
	@echo "setup: fetching the interaction page's JavaScript dependencies and bundling it"
	@cd $(WEB) && npm ci --no-audit --no-fund --loglevel=error && npm run --silent build
	@touch $@

setup: $(MSGS_STAMP) $(UI_BUNDLE) $(KERNELS_STAMP)

# The browser the page's tests drive (Debian's chromium; Playwright's own download is not
# reachable here).
$(BROWSER):
	@echo "setup: installing chromium for the interaction page's tests"
	@apt-get install -y -qq chromium >/dev/null || \
		(apt-get update -qq && apt-get install -y -qq chromium >/dev/null)

# nftables, with which the launched tests drop a share of the datagrams between network-namespace
# hosts (tests/launch/test_hosts.py: packet loss).
$(NFT): | $(BROWSER)  # after it: one apt-get at a time holds the package lock
	@echo "setup: installing nftables for the network fault tests"
	@apt-get install -y -qq nftables >/dev/null || \
		(apt-get update -qq && apt-get install -y -qq nftables >/dev/null)

# The set-up steps side by side (the Python install, the page's bundle and the browser do not
# wait for each other), then the suite on both cores (tests/conftest.py: each module that
# launches node processes whole on one worker, on a ROS domain of its own, two side by side at
# most, the rest shared out between them), ending with its ten slowest tests.
test:
	@$(MAKE) --no-print-directory -j3 setup $(BROWSER) $(NFT)
	$(VENV)/bin/ruff check --quiet $(PY_SOURCES)
	$(VENV)/bin/ruff format --check --quiet $(PY_SOURCES)
	$(PY) -m pytest -q -n 2 --dist loadgroup --durations=10

demo:
	@$(MAKE) --no-print-directory -j3 setup
	$(VENV)/bin/its demo --out $(DEMO_OUT)

# Performance measurements, pinned to one core (numba may start a kernel thread per core for
# the two-core figures; the launched systems unpin themselves); tables and plots go to
# docs/benchmarks/.
bench:
	@$(MAKE) --no-print-directory -j3 setup $(BROWSER)
	cd benchmarks && export NUMBA_NUM_THREADS=$$(nproc --all) && \
	  taskset -c 0 ../$(PY) run.py && taskset -c 0 ../$(PY) accuracy.py && ../$(PY) sim_nodes.py && \
	  taskset -c 0 ../$(PY) stores.py && ../$(PY) cli.py && ../$(PY) sweeps.py

clean:
	rm -rf $(VENV) build out
