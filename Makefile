# Fresh machine: `make demo` (main job on a small default) and `make test` (the test suite).
# Both create .venv themselves: torch 2.13.0 (CPU wheel) first, then the package.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: demo tour test test-slow lint bench bench-learning reproduce venv clean

$(BIN)/.installed: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $@

venv: $(BIN)/.installed

demo: venv
	$(BIN)/python train.py --preset demo --overwrite

tour: venv
	$(BIN)/python -m deeprm.demo

test: venv
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-slow: venv
	$(BIN)/python -m pytest -q -m slow -n 0

lint: venv
	$(BIN)/ruff check .

bench: venv
	$(BIN)/python benchmarks/env_throughput.py

bench-learning: venv
	$(BIN)/python benchmarks/learning.py

# The paper's Figs. 4 and 6, RM drawings and runs/paper/results.md (32 runs, long on 2 cores;
# resumable: run it again to continue a killed sweep).
reproduce: venv
	$(BIN)/python -m deeprm.experiments paper

clean:
	rm -rf $(VENV) *.egg-info
