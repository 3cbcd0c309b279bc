# robustgait: `make run` (the whole pipeline on the default gait), `make test` (everything)
# and `make test-fast` (the edit loop: every test not marked slow).
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
SPEC   ?= gaits/trot_0p5.toml
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/robustgait run $(SPEC)

test: $(STAMP)
	$(VENV)/bin/ruff check robustgait tests bench studies
	$(VENV)/bin/pytest

test-fast: $(STAMP)
	$(VENV)/bin/ruff check robustgait tests bench studies
	$(VENV)/bin/pytest -m "not slow"

bench: $(STAMP)
	$(PY) bench/run.py

clean:
	rm -rf artifacts/*/ .pytest_cache .ruff_cache build *.egg-info
