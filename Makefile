# One command to set up and run the demo, one to set up and run the tests.
#   make demo   - create .venv, install atm-dnf (runtime dependencies only), fly Section V
#   make test   - create .venv, install atm-dnf with its dev tools, lint, type-check, test
#   make bench  - the benchmarks whose figures are quoted in README.md
#   make compare - the kinematic vs JSBSim comparison of the scaled Section V

PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RUNTIME_STAMP := $(VENV)/.runtime

.PHONY: demo test lint typecheck pytest bench compare clean

# the development tools (tests, lint, type-check, Dask for the cluster tests)
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,bluesky]"
	touch $(STAMP) $(RUNTIME_STAMP)

# atm-dnf and its runtime dependencies only (the dev install above includes them)
$(RUNTIME_STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $(RUNTIME_STAMP)

demo: $(RUNTIME_STAMP)
	$(BIN)/atm-dnf run scenarios/seed_4agents.toml --out runs/seed_4agents

lint: $(STAMP)
	$(BIN)/ruff check atm_dnf autopilot analysis tests benchmarks
	$(BIN)/ruff format --check atm_dnf autopilot analysis tests benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadgroup --durations=20

test: lint typecheck pytest

$(VENV)/.bench-installed: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,bench]"
	touch $(VENV)/.bench-installed

bench: $(VENV)/.bench-installed
	$(BIN)/python benchmarks/bench_planner.py
	$(BIN)/python benchmarks/bench_jsbsim.py
	$(BIN)/python benchmarks/bench_mavlink.py
	$(BIN)/python benchmarks/bench_batch.py
	$(BIN)/python benchmarks/bench_bluesky.py

compare: $(STAMP)
	$(BIN)/atm-dnf compare scenarios/seed_4agents_c172p.toml --out runs/seed_compare --open-loop

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
