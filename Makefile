# iwr-calib: the two set-up commands of the README.
#   make demo   simulate the thesis' POE experiment, calibrate, validate, write out/
#   make test   lint (ruff + mypy on iwr_calib/), then run the test suite
#   make lint   ruff check iwr_calib, mypy and lint-imports (the layers; configured in pyproject.toml)
#   make mutants  a sampled mutation-testing run over the core modules (tools/mutants.py, ~30 min)
#   make notebooks  execute notebooks/*.ipynb (quick settings) and store them with their outputs
# They bootstrap a local virtual environment (.venv) from pyproject.toml when it is missing
# or older than pyproject.toml.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo lint test bench notebooks mutants clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/iwr-calib demo --out out --force

lint: $(STAMP)
	$(PY) -m ruff check iwr_calib
	$(PY) -m mypy --cache-dir .mypy_cache
	$(VENV)/bin/lint-imports

test: lint
	$(PY) -m pytest -n 2 -q

notebooks: $(STAMP)
	$(PY) notebooks/execute.py

bench: $(STAMP)
	$(PY) benchmarks/run.py
	$(PY) benchmarks/bench_targets.py
	$(PY) benchmarks/bench_scale.py

mutants: $(STAMP)
	$(PY) tools/mutants.py -n $${MUTANTS:-90} --json out/mutants.json

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
