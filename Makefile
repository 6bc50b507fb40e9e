# skyflock: one file to set up and run everything.
#   make run    set up (.venv) and run the main job: the paper's formation, figures + metrics
#   make test   set up (.venv) and run the test suite
#   make paper  every paper scenario into out/
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup run test paper clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

setup: $(STAMP)

run: setup
	$(BIN)/skyflock run paper-fig6 --out out/paper-fig6

test: setup
	$(BIN)/python -m pytest

paper: setup
	for s in paper-fig3 paper-fig5 paper-fig6 paper-fig7 paper-fig8 l1-torque-disturbance; do \
		$(BIN)/skyflock run $$s --out out/$$s || exit 1; done

clean:
	rm -rf out .pytest_cache
