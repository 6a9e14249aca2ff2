# make demo | make test | make extension | make bench
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
LTS := .venv-lts
PY := $(VENV)/bin/python
BLENDER_EXT = $(shell $(PY) -c "import bpy, os; print(os.path.join(bpy.utils.system_resource('SCRIPTS'), 'addons_core', 'bl_pkg', 'cli', 'blender_ext.py'))" 2>/dev/null)
VERSION := $(shell sed -n 's/^version = "\(.*\)"/\1/p' blender_manifest.toml)

.PHONY: lint demo test test-core test-blender test-lts extension bench ui-test clean

$(VENV)/.installed: requirements-test.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --disable-pip-version-check -r requirements-test.txt
	touch $@

$(LTS)/.installed: requirements-lts.txt
	$(PYTHON) -m venv $(LTS)
	$(LTS)/bin/pip install --quiet --disable-pip-version-check -r requirements-lts.txt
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

## Everything: the numpy core and the extension on Blender 5.0, then the extension on Blender 4.2 LTS
test: lint test-core test-blender test-lts

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .

test-core: $(VENV)/.installed
	$(PY) -m pytest tests --ignore=tests/blender

test-blender: $(VENV)/.installed
	$(PY) -m pytest tests/blender

test-lts: $(LTS)/.installed
	$(LTS)/bin/python -m pytest tests/blender -p no:cacheprovider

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
	$(PY) -m benchmarks.bench_addon
	$(PY) -m benchmarks.bench_distortion
	$(PY) -m benchmarks.bench_lens_solve
	$(PY) -m benchmarks.bench_lines
	$(PY) -m benchmarks.bench_match_photo
	$(BENCH_VIEWS)/bin/python -m benchmarks.bench_views

## The viewport tool in a real Blender 4.3 window (Debian 13 in a cached folder, Xvfb); screenshots in out/ui/
ui-test: extension
	bash devtools/ui_test.sh

clean:
	rm -rf dist out .pytest_cache
