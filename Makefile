# Two commands set up everything from nothing (see README):
#   make benchmark   the main job: the three-mode comparison, table + figure in runs/benchmark/
#   make test        the test suite
# Both create or reuse .venv at the repo root. constraints.txt pins torch to the CPU
# build kept on this machine's disk (never the multi-GB CUDA build) and mujoco to 4.0.1.

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl

.PHONY: install benchmark demo test bench lint clean docs results

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[rl,dev,ray,docs]"
	@touch $@

install: $(STAMP)

benchmark: $(STAMP)
	$(VENV)/bin/pvf benchmark --out runs/benchmark

demo: $(STAMP)
	$(VENV)/bin/pvf demo --out runs/demo

test: $(STAMP)
	$(PY) -m pytest -n 2 --durations=10

bench: $(STAMP)
	$(PY) scripts/bench_env.py
	$(PY) scripts/bench_guides.py

# The documentation site (Sphinx, furo, MyST), warnings as errors, into docs/_build/html.
# docs/ also holds images, so the target is .PHONY: make would otherwise call it up to date.
docs: $(STAMP)
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs docs/_build/html

# Long (tens of minutes, not part of the tests): rerun every command of the results pages,
# which rewrites their tables and figures under docs/results/, then rebuild the site.
results: $(STAMP)
	$(PY) scripts/results.py --all
	$(MAKE) docs

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(VENV) build dist *.egg-info runs docs/_build
