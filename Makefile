# cvatool: the README's two commands are `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export TTY_COMPATIBLE ?= 0

.PHONY: install venv demo test test-all test-signals fuzz lint bench bench-quick sample-data docs-images reproduce reproduce-tables reproduce-learning clean

venv install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,bench,dask,gym,minari]'
	touch $(STAMP)

DEMO_LOG := sample_data/explore_random.mcap

demo: $(STAMP)
	$(BIN)/cvatool identify $(DEMO_LOG) -o out/demo
	# The log again, to resample its episodes: how sure each class is (README, classify).
	$(BIN)/cvatool classify $(DEMO_LOG) --bootstrap 200 --plot-file out/demo/classification.png
	@echo "models in out/demo/, classification plot (with the bootstrap): out/demo/classification.png"

test: $(STAMP)
	$(BIN)/cvatool --help > /dev/null
	$(BIN)/python -m pytest -q -m "not slow"

test-all: $(STAMP)
	$(BIN)/python -m pytest -q

# Ctrl-C, SIGTERM and kill -9 at seeded random points (a few minutes; one point of each kind is in make test).
test-signals: $(STAMP)
	$(BIN)/python -m pytest -q tests/test_signals.py

# Mutation fuzzing of every reading command (tests/fuzz_logs.py); FUZZ_RUNS mutated files, seeded.
# It fails on any traceback or hang.  A short version (3 files) runs in make test (tests/test_fuzz.py).
FUZZ_RUNS ?= 300
FUZZ_SEED ?= 0
fuzz: $(STAMP)
	$(BIN)/python tests/fuzz_logs.py --runs $(FUZZ_RUNS) --seed $(FUZZ_SEED) --jobs 2

lint: $(STAMP)
	$(BIN)/ruff check cvatool tests bench experiments
	$(BIN)/ruff format --check cvatool tests bench experiments
	$(BIN)/mypy
	# The tests too, bodies included, without annotating every test function.
	$(BIN)/mypy --allow-untyped-defs --allow-incomplete-defs tests

bench: $(STAMP)
	$(BIN)/python -m bench

sample-data: $(STAMP)
	$(BIN)/python -m cvatool.sim.sample_data sample_data

docs-images: $(STAMP)
	$(BIN)/python -m cvatool.sim.pictures docs/img

reproduce: reproduce-tables reproduce-learning

reproduce-tables: $(STAMP)
	mkdir -p out
	$(BIN)/cvatool reproduce tables --plot-file out/reproduce_tables.png --markdown out/reproduce_tables.md
	# The same in the world before issue 16 (README: why the defaults changed).
	$(BIN)/cvatool reproduce tables --plot-file out/reproduce_former_world.png --markdown out/reproduce_former_world.md \
	  --set robot.collision_rule=cancel-both --set dt=0.1 --set explore.speed=none --set explore.steer_deg=none

reproduce-learning: $(STAMP)
	$(BIN)/cvatool reproduce learning

clean:
	rm -rf out $(VENV) build dist *.egg-info .pytest_cache .mypy_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
