# rigidfold — every target creates .venv on first use, so a fresh clone needs nothing but
# python3 (>= 3.11) on the PATH.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DEMO   := build/demo

# The least-norm solver's fast backend (rigidfold/linalg.py): CHOLMOD through scikit-sparse,
# built against Debian's SuiteSparse, on Debian's OpenBLAS (4x faster supernodal factors
# than the reference BLAS). Installed as root when apt-get exists; otherwise, or if the
# build fails, rigidfold uses scipy's SuperLU (about 4x slower at 100k vertices).
DEB_PACKAGES := libsuitesparse-dev libopenblas0-pthread

.PHONY: venv demo test test-all bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,rig,sim,sweep]'
	@if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  dpkg -s $(DEB_PACKAGES) >/dev/null 2>&1 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	    apt-get install -y -qq $(DEB_PACKAGES) >/dev/null; } || \
	  echo "note: apt-get install $(DEB_PACKAGES) failed"; \
	fi
	@$(PY) -m pip install --quiet -e '.[cholmod]' >$(VENV)/cholmod-install.log 2>&1 || \
	  echo "note: scikit-sparse did not install (needs libsuitesparse-dev; log in $(VENV)/cholmod-install.log)"
	@$(PY) -c "from rigidfold.linalg import available_backends as a; b = a(); \
	  print('least-norm backend:', b[0], '(installed:', ', '.join(b) + ')')"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	mkdir -p $(DEMO)
	$(VENV)/bin/rigidfold examples
	$(VENV)/bin/rigidfold tessellate --example dome:n=6 --scale 0.8 -o $(DEMO)/initial.fold
	$(VENV)/bin/rigidfold design --example dome:n=6 --scale 0.8 --fold-limit 170deg -o $(DEMO)
	$(VENV)/bin/rigidfold info $(DEMO)/pattern.fold --json $(DEMO)/info.json --plot $(DEMO)/folded.png
	$(VENV)/bin/rigidfold fold $(DEMO)/pattern.fold -o $(DEMO)
	@# 0.5 mm relief holes at the vertices: what `simulate` below says 0.5 mm steel panels need
	$(VENV)/bin/rigidfold gcode $(DEMO)/pattern.fold --machine laser-grbl --vertex-relief 0.5 -o $(DEMO)/dome.gcode
	$(VENV)/bin/rigidfold stream $(DEMO)/dome.gcode --port 'grblemu://?baud=1000000' --check -q
	@# exit 3 is a verdict ("infeasible", with reasons in sim.json), not a failure of the demo
	$(VENV)/bin/rigidfold simulate $(DEMO)/pattern.fold --thickness 0.5mm --material steel --vertex-relief 0.5 -o $(DEMO) || test $$? -eq 3
	@echo "demo written to $(DEMO)/"

test: $(STAMP)
	$(PY) -m pytest -q -m "not slow"

test-all: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	@$(PY) -m pip install --quiet -e '.[bench]' || echo "note: python-fcl did not install; the collision benchmark skips that comparison"
	$(PY) -m benchmarks

clean:
	rm -rf build .pytest_cache
