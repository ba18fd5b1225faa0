VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install demo test lint clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

# torch first (CPU wheel), then the package with its extras
$(STAMP): $(PY) setup.cfg pyproject.toml
	$(PY) -m pip install torch==2.13.0
	$(PY) -m pip install -e ".[tests,zoo,mujoco,plots,ray]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sb3-delayed demo

lint: $(STAMP)
	$(VENV)/bin/ruff check sb3_delayed tests examples benchmarks

test: $(STAMP) lint
	$(PY) -m pytest -q --timeout=900 --durations=15 tests

clean:
	rm -rf $(VENV) build *.egg-info
