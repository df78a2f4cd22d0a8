# Both targets do all set-up on a fresh machine: create .venv, install, run.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= results/reproduction

.PHONY: reproduce test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,mujoco,pinocchio,parquet,urdf]'
	touch $(STAMP)

reproduce: $(STAMP)
	$(VENV)/bin/closedchain reproduce --force --out $(OUT)

test: $(STAMP)
	$(PY) -m ruff check src tests benchmarks
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench_compiled.py
	$(PY) benchmarks/bench_plants.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_friction.py
	$(PY) benchmarks/bench_urdf.py
	$(PY) benchmarks/bench_closed3d.py
	$(PY) benchmarks/bench_control3d.py

clean:
	rm -rf $(VENV) results
