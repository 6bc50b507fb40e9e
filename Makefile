# skyflock: one file to set up and run everything.
#   make run    set up (.venv) and run the main job: the paper's formation as four processes over DDS
#   make test   set up (.venv) and run the test suite (as root: installs Fast DDS for the interop tests)
#   make lint   ruff over the repository and mypy over src/ (also .pre-commit-config.yaml's hooks)
#   make paper  every paper scenario into out/
#   make secure-setup  (root) the DDS Security build in .venv-secure; make test-secure: its tests
#   make bench  set up (.venv + the bench extra, ddsperf as root) and run python -m benchmarks
#   make ros2-setup  ROS 2 Kilted (rclpy on Fast DDS, PyPI wheels) in .venv-ros2 for tests/test_ros2.py
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup run test lint paper clean interop-deps netlab-deps secure-setup test-secure \
	bench bench-deps ros2-setup

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

setup: $(STAMP)

run: setup
	$(BIN)/skyflock launch paper-fig6 --out out/paper-fig6

# Fast DDS 2.9 (Debian packages) for tests/test_interop.py, and Cyclone's own IDL compiler
# (idlc, in cyclonedds-dev) that tests/test_cvehicle.py checks comms.cvehicle's ops against;
# without them those tests skip.
INTEROP_PKGS := libfastrtps-dev fastddsgen cyclonedds-dev

interop-deps:
	@if command -v fastddsgen >/dev/null 2>&1 && command -v idlc >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		export DEBIAN_FRONTEND=noninteractive; \
		apt-cache show $(INTEROP_PKGS) >/dev/null 2>&1 || apt-get update -qq || exit 1; \
		apt-get install -y -qq $(INTEROP_PKGS) || exit 1; \
	else echo "interop-deps: fastddsgen or idlc not found and not root: the interop tests will skip"; fi

# nftables and iproute2 for the private lossy hosts of tests/test_faults.py (network
# namespaces, root only); without them those tests skip with the reason.
netlab-deps:
	@if command -v nft >/dev/null 2>&1 && command -v ip >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		export DEBIAN_FRONTEND=noninteractive; \
		apt-cache show nftables iproute2 >/dev/null 2>&1 || apt-get update -qq || exit 1; \
		apt-get install -y -qq nftables iproute2 || exit 1; \
	else echo "netlab-deps: nft/ip not found and not root: the network-namespace tests will skip"; fi

# ruff (rules in pyproject.toml's [tool.ruff]) and mypy (files and strictness in [tool.mypy]);
# make test runs it first: a finding fails the test command (and CI).
lint: setup
	$(BIN)/ruff check .
	$(BIN)/mypy

# ROS 2 Kilted from PyPI (rclpy with Fast DDS and the message packages, no ROS installation)
# in a venv of its own: tests/test_ros2.py runs a real ROS 2 node from it, in its own process
# (its Fast DDS and skyflock's Cyclone DDS never share one). Without it those tests skip.
ROS2_VENV ?= .venv-ros2
ROS2_PKGS := 'ros-kilted-rclpy[fastrtps]' ros-kilted-nav-msgs ros-kilted-geometry-msgs \
	ros-kilted-visualization-msgs ros-kilted-rosgraph-msgs

ros2-setup:
	@if $(ROS2_VENV)/bin/python -c 'import rclpy, nav_msgs.msg, visualization_msgs.msg' \
		>/dev/null 2>&1; then :; \
	elif $(PYTHON) -m venv $(ROS2_VENV) && $(ROS2_VENV)/bin/python -m pip install --quiet \
		$(ROS2_PKGS); then :; \
	else rm -rf $(ROS2_VENV); \
		echo "ros2-setup: ROS 2 wheels not installable here: the ROS 2 tests will skip"; fi

# The tests marked parallel (no DDS, no wall-clock timing) run on two processes (pytest-xdist);
# then the others one at a time, as their timing needs. PYTEST_ARGS: more of pytest's options.
PARALLEL := -m 'parallel and not serial'
SERIAL   := -m 'not parallel or serial'

# The first run compiles the built-in loops into Numba's cache (about 2 min on two cores), the
# first launch the agents' kernels (1.3 min more): both are started first, side by side and
# beside the linters and the installs, instead of inside the first test that needs them.
test: setup
	@$(BIN)/skyflock run paper-fig3 --set duration=0.1 --no-plots --out $(VENV)/warm-up \
		>$(VENV)/warm-up.log 2>&1 & warm=$$!; \
	$(BIN)/skyflock compile paper-fig6 --only agents >$(VENV)/warm-agents.log 2>&1 & agents=$$!; \
	$(MAKE) --no-print-directory lint interop-deps netlab-deps ros2-setup; rc=$$?; \
	wait $$warm || echo "test: the warm-up run failed (see $(VENV)/warm-up.log)"; \
	wait $$agents || echo "test: compiling the agents' kernels failed (see $(VENV)/warm-agents.log)"; \
	exit $$rc
	$(BIN)/python -m pytest $(PARALLEL) -n 2 --dist worksteal $(PYTEST_ARGS)
	$(BIN)/python -m pytest $(SERIAL) $(PYTEST_ARGS)
	$(MAKE) --no-print-directory test-secure

# DDS Security (docs/security.md): Debian's Cyclone DDS 0.10 with its security plugins and the
# cyclonedds 0.10 binding built against it, in a second venv; apt-get needs root. test-secure
# runs the security tests there, or says in one line why it skips (not root, no apt-get).
SECURE_VENV ?= .venv-secure

secure-setup:
	sh scripts/secure-setup.sh $(PYTHON) $(SECURE_VENV)

test-secure:
	@sh scripts/secure-setup.sh $(PYTHON) $(SECURE_VENV) || { rc=$$?; [ $$rc = 3 ] && exit 0; exit $$rc; }; \
	$(SECURE_VENV)/bin/python -m pytest tests/test_security.py

# ddsperf (Debian's cyclonedds-tools), the C side of the DDS round-trip benchmark; without it
# that row is skipped with the reason. The bench extra adds RotorPy for its comparison row.
bench-deps:
	@if command -v ddsperf >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		export DEBIAN_FRONTEND=noninteractive; \
		apt-cache show cyclonedds-tools >/dev/null 2>&1 || apt-get update -qq || exit 1; \
		apt-get install -y -qq cyclonedds-tools || exit 1; \
	else echo "bench-deps: ddsperf not found and not root: the ddsperf row will be skipped"; fi

$(VENV)/.bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test,bench]'
	touch $@

bench: $(VENV)/.bench bench-deps
	nice -n 10 $(BIN)/python -m benchmarks --out out/bench/bench.json

paper: setup
	for s in paper-fig3 paper-fig5 paper-fig6 paper-fig7 paper-fig8 l1-torque-disturbance; do \
		$(BIN)/skyflock run $$s --out out/$$s || exit 1; done

clean:
	rm -rf out .pytest_cache
