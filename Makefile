# make demo | make test | make test-latest | make extension | make bench | make ui-test
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
LTS := .venv-lts
LTS45 := .venv-4.5
NUMPY2 := .venv-numpy2
PY := $(VENV)/bin/python
BLENDER_EXT = $(shell $(PY) -c "import bpy, os; print(os.path.join(bpy.utils.system_resource('SCRIPTS'), 'addons_core', 'bl_pkg', 'cli', 'blender_ext.py'))" 2>/dev/null)
VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' blender_manifest.toml)

.PHONY: lint demo test test-core test-core-numpy2 test-blender test-lts test-lts45 test-latest extension bench ui-test clean

$(VENV)/.installed: requirements-test.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-test.txt
	touch $@

$(LTS)/.installed: requirements-lts.txt
	$(PYTHON) -m venv $(LTS)
	$(LTS)/bin/pip install --quiet --disable-pip-version-check -r requirements-lts.txt
	touch $@

$(LTS45)/.installed: requirements-4.5.txt
	$(PYTHON) -m venv $(LTS45)
	$(LTS45)/bin/pip install --quiet --disable-pip-version-check -r requirements-4.5.txt
	touch $@

$(NUMPY2)/.installed: requirements-numpy2.txt
	$(PYTHON) -m venv $(NUMPY2)
	$(NUMPY2)/bin/pip install --quiet --disable-pip-version-check -r requirements-numpy2.txt
	touch $@

BENCH_VIEWS := .venv-bench-views

$(BENCH_VIEWS)/.installed: requirements-bench-views.txt
	$(PYTHON) -m venv $(BENCH_VIEWS)
	$(BENCH_VIEWS)/bin/pip install --quiet --disable-pip-version-check -r requirements-bench-views.txt
	touch $@

$(VENV)/.bench-installed: $(VENV)/.installed requirements-bench.txt
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-bench.txt
	touch $@

## The main job: build a scene, solve its camera through the lens, write out/demo.blend and out/demo.png
demo: $(VENV)/.installed
	$(PY) demo/demo.py

## Everything that runs on this machine's Python 3.11: the numpy core on numpy 1.26 and 2, the extension
## on Blender 5.0, 4.2 LTS and 4.5 LTS
test: lint test-core test-core-numpy2 test-blender test-lts test-lts45

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .

test-core: $(VENV)/.installed
	$(PY) -m pytest tests --ignore=tests/blender

test-blender: $(VENV)/.installed
	$(PY) -m pytest tests/blender

test-lts: $(LTS)/.installed
	$(LTS)/bin/python -m pytest tests/blender -p no:cacheprovider

test-core-numpy2: $(NUMPY2)/.installed
	$(NUMPY2)/bin/python -m pytest tests --ignore=tests/blender -p no:cacheprovider

test-lts45: $(LTS45)/.installed
	$(LTS45)/bin/python -m pytest tests/blender -p no:cacheprovider

## Blender 5.2 LTS and 5.3 (Python 3.13, numpy 2) and the core on their numpy, in a Debian 13 folder (needs root)
test-latest:
	bash devtools/latest_test.sh

## dist/tltc-<version>.zip, built and validated with Blender's own extension tool
extension: $(VENV)/.installed
	mkdir -p dist
	$(PY) "$(BLENDER_EXT)" validate .
	$(PY) "$(BLENDER_EXT)" build --source-dir . --output-dir dist
	@echo "built dist/tltc-$(VERSION).zip"

## Timings side by side with OpenCV, scipy and the Gleicher-Witkin formulation (not part of make test)
bench: $(VENV)/.bench-installed $(BENCH_VIEWS)/.installed
	$(PY) -m benchmarks.bench_solve
	$(PY) -m benchmarks.bench_robust
	$(PY) -m benchmarks.bench_drag
	$(PY) -m benchmarks.bench_animation
	$(PY) -m benchmarks.bench_object
	$(PY) -m benchmarks.bench_addon
	$(PY) -m benchmarks.bench_distortion
	$(PY) -m benchmarks.bench_lens_solve
	$(PY) -m benchmarks.bench_lines
	$(PY) -m benchmarks.bench_match_photo
	$(PY) -m benchmarks.bench_engine
	$(PY) -m benchmarks.bench_bundle
	$(BENCH_VIEWS)/bin/python -m benchmarks.bench_views

## The viewport tool in a real Blender 4.3 window (Debian 13 in a cached folder, Xvfb); screenshots in out/ui/
ui-test: extension
	bash devtools/ui_test.sh

clean:
	rm -rf dist out .pytest_cache
