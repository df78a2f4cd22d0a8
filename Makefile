# Both targets do all set-up on a fresh machine: create .venv, install, run.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= results/reproduction

DOCS_STAMP := $(VENV)/.installed-docs
DOCS_BUILT := docs/generated/.built
DOCS_INPUTS := $(shell find src docs/_gen docs/data docs/tutorials -type f \( -name '*.py' -o \
	-name '*.toml' -o -name '*.json' \) 2>/dev/null) $(wildcard benchmarks/results.json)

.PHONY: reproduce test bench docs clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,mujoco,pinocchio,parquet,urdf]'
	touch $(STAMP)

$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,mujoco,pinocchio,parquet,urdf,docs]'
	touch $(DOCS_STAMP)

reproduce: $(STAMP)
	$(VENV)/bin/closedchain reproduce --force --out $(OUT)

# pytest-xdist: one worker per core (at most 4), whole files per worker so that a module's
# expensive fixtures (the reproduction and validation studies) are computed once.
test: $(STAMP)
	$(PY) -m ruff check src tests benchmarks docs/_gen
	$(PY) -m ruff format --check src tests benchmarks docs/_gen
	$(PY) -m mypy
	$(PY) -m pytest -q -n auto --maxprocesses 4 --dist loadfile

bench: $(STAMP)
	$(PY) benchmarks/bench_compiled.py
	$(PY) benchmarks/bench_plants.py
	$(PY) benchmarks/bench_sweep.py
	$(PY) benchmarks/bench_friction.py
	$(PY) benchmarks/bench_urdf.py
	$(PY) benchmarks/bench_closed3d.py
	$(PY) benchmarks/bench_control3d.py
	$(PY) benchmarks/bench_mujoco3d.py
	$(PY) benchmarks/bench_compiled3d.py

# The site: docs/_gen/build.py runs the commands on the shipped scenarios and writes the
# generated pages (again only when a source, scenario or data file changed), then
# mkdocs builds site/ with --strict (and the offline check of docs/_gen/hooks.py); not
# --quiet, which drops the warnings that --strict counts.
$(DOCS_BUILT): $(DOCS_STAMP) $(DOCS_INPUTS)
	$(PY) docs/_gen/build.py
	touch $(DOCS_BUILT)

docs: $(DOCS_BUILT)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict
	@echo "site/index.html: the documentation (offline)"

clean:
	rm -rf $(VENV) results site docs/generated docs/gallery docs/results
