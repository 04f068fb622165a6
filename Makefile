# `make demo` runs the main job, `make test` the fast tests, `make test-all` every test (CI);
# each installs into .venv first if needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test test-all lint bench docs clean

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	# The CPU build of torch first: an unpinned torch pulls a multi-GB CUDA build.
	$(BIN)/python -m pip install --quiet torch==2.13.0
	$(BIN)/python -m pip install --quiet -e ".[dev,sweep,viewer,ecosystem]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/mrcap demo --out results

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The browser tests run in a process of their own: after the rest of the suite in one process,
# the keyboard test of the page timed out in 2 of 2 fresh-clone runs, and never alone.
BROWSER := tests/training/viewer/test_viewer_browser.py

test-all: $(STAMP)
	$(BIN)/python -m pytest -q -m "" --durations=15 --ignore=$(BROWSER)
	$(BIN)/python -m pytest -q -m "" $(BROWSER)

lint: $(STAMP)
	$(BIN)/ruff check mrcap_env policies training tests benchmarks
	$(BIN)/ruff format --check mrcap_env policies training tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_env.py
	$(BIN)/python benchmarks/bench_planner.py

# Rewrites the result tables in README.md and docs/ from the JSON under docs/results/, and the
# command reference in docs/cli.md from the `mrcap` parser.
docs: $(STAMP)
	$(BIN)/python -m training.experiments.docs_tables

clean:
	rm -rf $(VENV) results .pytest_cache
