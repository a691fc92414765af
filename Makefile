# rigidfold — every target creates .venv on first use, so a fresh clone needs nothing but
# python3 (>= 3.11) on the PATH.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO   := build/demo

.PHONY: demo test test-all bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	mkdir -p $(DEMO)
	$(VENV)/bin/rigidfold examples
	$(VENV)/bin/rigidfold tessellate --example dome:n=6 --scale 0.8 -o $(DEMO)/dome.fold
	$(VENV)/bin/rigidfold info $(DEMO)/dome.fold --json $(DEMO)/info.json --plot $(DEMO)/dome.png
	@echo "demo written to $(DEMO)/"

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) -m benchmarks

clean:
	rm -rf build .pytest_cache
