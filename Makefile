# skyflock: one file to set up and run everything.
#   make run    set up (.venv) and run the main job: the paper's formation, figures + metrics
#   make test   set up (.venv) and run the test suite (as root: installs Fast DDS for the interop tests)
#   make paper  every paper scenario into out/
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup run test paper clean interop-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

setup: $(STAMP)

run: setup
	$(BIN)/skyflock run paper-fig6 --out out/paper-fig6

# Fast DDS 2.9 (Debian packages) for tests/test_interop.py; without it those tests skip.
INTEROP_PKGS := libfastrtps-dev fastddsgen

interop-deps:
	@if command -v fastddsgen >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		export DEBIAN_FRONTEND=noninteractive; \
		apt-cache show $(INTEROP_PKGS) >/dev/null 2>&1 || apt-get update -qq || exit 1; \
		apt-get install -y -qq $(INTEROP_PKGS) || exit 1; \
	else echo "interop-deps: fastddsgen not found and not root: the Fast DDS interop tests will skip"; fi

test: setup interop-deps
	$(BIN)/python -m pytest

paper: setup
	for s in paper-fig3 paper-fig5 paper-fig6 paper-fig7 paper-fig8 l1-torque-disturbance; do \
		$(BIN)/skyflock run $$s --out out/$$s || exit 1; done

clean:
	rm -rf out .pytest_cache
