# BridgeLife — `make report` writes the life-prediction report of the default scenario
# into results/paper, `make test` runs the test suite, `make demo` one crossing.
# Each creates the virtual environment when it is missing.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# torch is installed first, pinned. On this machine `pip install torch==2.13.0` picks the CPU
# wheel that lies on its local disk (pip is configured with a find-links folder here). The pin
# does not choose the build: on another machine it gets the multi-GB CUDA build from PyPI.
# There choose the CPU build with its index:
#   make test TORCH_INDEX="--index-url https://download.pytorch.org/whl/cpu"
# --no-cache-dir: pip keeps no second copy of the wheels in its cache (a CI run once
# stopped with "No space left on device" while installing torch).
TORCH   := torch==2.13.0
TORCH_INDEX ?=

.PHONY: venv demo report report-quick test lint bench mutants clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --no-cache-dir --upgrade pip
	$(BIN)/python -m pip install -q --no-cache-dir $(TORCH_INDEX) $(TORCH)
	$(BIN)/python -m pip install -q --no-cache-dir -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/bridgelife simulate --vehicle hs20 --speed 20 --road-class good --seed 1

report: $(STAMP)
	$(BIN)/bridgelife report --config experiments/configs/paper.toml --out results/paper

report-quick: $(STAMP)
	$(BIN)/bridgelife report --config experiments/configs/quick.toml --out results/quick

test: $(STAMP)
	$(BIN)/ruff check physics surrogate reliability experiments tests benchmarks
	$(BIN)/python -m pytest -n 2 -q

# Deliberate bugs in copies of the code (tools/mutants.py): every one must fail the tests.
# MUTANTS_ARGS=--full runs the whole suite per mutant; -j 2 runs two at a time.
mutants: $(STAMP)
	$(BIN)/python tools/mutants.py $(MUTANTS_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check physics surrogate reliability experiments tests benchmarks

bench: $(STAMP)
	$(BIN)/python -m pip install -q -e '.[bench]'
	$(BIN)/python benchmarks/bench_crossing.py
	$(BIN)/python benchmarks/bench_opensees.py
	$(BIN)/python benchmarks/bench_doe.py
	$(BIN)/python benchmarks/bench_life.py --model results/bench/life_model.pt
	$(BIN)/python benchmarks/bench_form.py --model results/bench/life_model.pt

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
