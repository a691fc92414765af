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
# The report tests render report.html in a real headless Chromium (Debian's package; the
# tests skip with a reason without it) and validate path.glb with the Khronos glTF
# validator from npm, installed into .venv/node (skipped likewise without node/npm).
DEB_BROWSER  := chromium
GLTF_VALIDATOR := gltf-validator@2.0.0-dev.3.10
# three.js for the report's 3D view: vendored (committed) in rigidfold/report/vendor/three
# at this version; `make vendor-three` fetches it again from npm.
THREE_VERSION := 0.180.0
THREE_DIR := rigidfold/report/vendor/three
GALLERY := build/gallery
CORPUS ?= $(firstword $(wildcard tests/data/corpus) ../shared/corpus)

.PHONY: venv demo gallery vendor-three test test-all bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,rig,sim,sweep,fast]'
	@if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  dpkg -s $(DEB_PACKAGES) >/dev/null 2>&1 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	    apt-get install -y -qq $(DEB_PACKAGES) >/dev/null; } || \
	  echo "note: apt-get install $(DEB_PACKAGES) failed"; \
	fi
	@if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  dpkg -s $(DEB_BROWSER) >/dev/null 2>&1 || \
	  { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	    apt-get install -y -qq --no-install-recommends $(DEB_BROWSER) >/dev/null; } || \
	  echo "note: apt-get install $(DEB_BROWSER) failed (the browser tests will skip)"; \
	fi
	@if command -v npm >/dev/null 2>&1; then \
	  npm install --silent --no-audit --no-fund --prefix $(VENV)/node $(GLTF_VALIDATOR) || \
	  echo "note: npm install $(GLTF_VALIDATOR) failed (the glTF validator test will skip)"; \
	else echo "note: no npm: the glTF validator test will skip"; fi
	@$(PY) -m pip install --quiet -e '.[cholmod]' >$(VENV)/cholmod-install.log 2>&1 || \
	  echo "note: scikit-sparse did not install (needs libsuitesparse-dev; log in $(VENV)/cholmod-install.log)"
	@$(PY) -c "from rigidfold.linalg import available_backends as a; b = a(); \
	  print('least-norm backend:', b[0], '(installed:', ', '.join(b) + ')')"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	mkdir -p $(DEMO)
	$(VENV)/bin/rigidfold examples
	@# the whole chain on a bundled dome: design, develop, fold, MuJoCo (0.5 mm steel with
	@# 0.5 mm vertex reliefs), laser G-code, report. Exit 3 is a verdict (reasons in
	@# report.json), not a failure of the demo.
	$(VENV)/bin/rigidfold pipeline --example dome:n=6 --scale 0.8 --fold-limit 170deg \
	  --thickness 0.5mm --material steel --vertex-relief 0.5 --machine laser-grbl \
	  -o $(DEMO) || test $$? -eq 3
	$(VENV)/bin/rigidfold info $(DEMO)/pattern.fold --json $(DEMO)/info.json --plot $(DEMO)/folded.png -q
	$(VENV)/bin/rigidfold stream $(DEMO)/job.gcode --port 'grblemu://?baud=1000000' --check -q
	@echo "report: $(DEMO)/report.html"

# reports/: a small committed gallery (report.html + report.json of each run; the stage
# files stay in $(GALLERY)). Exit 3 (a verdict) is expected for some of them.
GALLERY_RUNS := dome saddle bell miura-ori
gallery: $(STAMP)
	mkdir -p reports
	$(VENV)/bin/rigidfold pipeline --example dome:n=4 --fold-limit 170deg --thickness 0.5mm \
	  --material steel --vertex-relief 0.5 --no-animation -o $(GALLERY)/dome -q || test $$? -eq 3
	$(VENV)/bin/rigidfold pipeline --example saddle:n=4 --thickness 0.3mm --material aluminium \
	  --vertex-relief 0.3 --no-animation -o $(GALLERY)/saddle -q || test $$? -eq 3
	@# a strongly curved bell at a small scale: designed and unfolded, but its 0.5 mm steel panels clash at a vertex
	$(VENV)/bin/rigidfold pipeline --example bell:n=4,c=1.2 --scale 0.5 --thickness 0.5mm \
	  --material steel --no-animation -o $(GALLERY)/bell -q || test $$? -eq 3
	$(VENV)/bin/rigidfold pipeline $(CORPUS)/origamisimulator/miura-ori.svg --thickness 1mm \
	  --material aluminium --no-animation -o $(GALLERY)/miura-ori -q || test $$? -eq 3
	for r in $(GALLERY_RUNS); do cp $(GALLERY)/$$r/report.html reports/$$r.html; \
	  cp $(GALLERY)/$$r/report.json reports/$$r.json; done
	$(PY) -m rigidfold.report.gallery reports $(GALLERY_RUNS) > reports/README.md
	@echo "gallery: reports/README.md"

# three.js, re-fetched from npm at the pinned version (only the files the report inlines)
vendor-three:
	rm -rf build/three && mkdir -p build/three $(THREE_DIR)
	cd build/three && npm pack --silent three@$(THREE_VERSION) >/dev/null && tar xzf three-$(THREE_VERSION).tgz
	cp build/three/package/build/three.core.min.js build/three/package/build/three.module.min.js \
	  build/three/package/examples/jsm/controls/OrbitControls.js build/three/package/LICENSE $(THREE_DIR)/

# The suite runs on TEST_WORKERS processes (pytest-xdist), a test file to a worker so that
# a module's fixtures (the README's commands, the sweep's serial table) run once. The
# compiled kernels are loaded (compiled into numba's cache, on a fresh clone) first, in one
# process, so that the workers only read the cache.
TEST_WORKERS ?= 2
PYTEST := $(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test: $(STAMP)
	@$(PY) -c "from rigidfold import _jit; _jit.ready()"
	$(PYTEST) -m "not slow"

test-all: $(STAMP)
	@$(PY) -c "from rigidfold import _jit; _jit.ready()"
	$(PYTEST)

bench: $(STAMP)
	@$(PY) -m pip install --quiet -e '.[bench]' || echo "note: python-fcl did not install; the collision benchmark skips that comparison"
	$(PY) -m benchmarks

clean:
	rm -rf build .pytest_cache
