# the interpreter of the venv: `make test PYTHON=python3.12` builds .venv-python3.12 with it and runs the suite
PYTHON ?= python3
VENV ?= $(if $(filter python3,$(PYTHON)),.venv,.venv-$(notdir $(PYTHON)))
PY := $(VENV)/bin/python
# test processes (pytest-xdist; each test runs torch on one thread)
TEST_WORKERS ?= 2
STAMP := $(VENV)/.installed

.PHONY: install demo test lint docs clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

# torch first (CPU wheel), then the package with its extras
$(STAMP): $(PY) setup.cfg pyproject.toml
	$(PY) -m pip install torch==2.13.0
	$(PY) -m pip install -e ".[tests,zoo,mujoco,plots,ray,docs]"
	touch $(STAMP)

install: $(STAMP)

# options of the demo: `make demo DEMO_ARGS=--full` adds the learning runs (minutes); see docs/getting_started.md
DEMO_ARGS ?=

demo: $(STAMP)
	$(VENV)/bin/sb3-delayed demo $(DEMO_ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check sb3_delayed tests examples benchmarks

# the documentation site; every warning (a broken reference, a missing figure) fails the build.
# -E: a fresh environment every time, so a warning is reported even when its page did not change
docs: $(STAMP)
	$(VENV)/bin/sphinx-build -E -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

test: $(STAMP) lint docs
	$(PY) -m pytest -q -n $(TEST_WORKERS) --timeout=900 --durations=15 tests

clean:
	rm -rf $(VENV) .venv-* build *.egg-info docs/_build
