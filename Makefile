# The two commands of the README. Both install what is missing first (scripts/setup.sh).
#   make demo          the whole pipeline on the bundled scene → ./mechatlas-demo/
#   make test          the whole test suite (what .ci/run calls): cargo test, then the Python
#                      package's pytest against the CLI binary cargo built
#   make test-napari   opt-in: the napari plugin on a headless napari viewer, in its own venv
#                      (napari is large to install; the plugin's pure functions run in make test)
# One release profile for everything: tests run optimised numerics and share one dependency build.
export CARGO_TARGET_DIR ?= $(HOME)/.cache/mechatlas-target
export CARGO_INCREMENTAL = 0
VENV = $(CURDIR)/comparisons/.venv
NAPARI_VENV ?= $(HOME)/.cache/mechatlas-napari-venv

.PHONY: demo test test-napari
demo:
	bash scripts/setup.sh
	cargo run --release --locked --quiet -- demo

test:
	bash scripts/setup.sh --python
	MECHATLAS_PYTHON=$(VENV)/bin/python cargo test --release --locked
	MECHATLAS_BIN=$(CARGO_TARGET_DIR)/release/mechatlas $(VENV)/bin/python -m pytest -q python/tests

test-napari:
	bash scripts/setup.sh --python
	cargo build --release --locked
	test -x $(NAPARI_VENV)/bin/python || python3 -m venv $(NAPARI_VENV)
	$(NAPARI_VENV)/bin/pip install -q --disable-pip-version-check -r python/requirements-napari.txt
	$(NAPARI_VENV)/bin/pip install -q --disable-pip-version-check --no-deps --force-reinstall $(VENV)/.mechatlas-wheels/mechatlas-*.whl
	MECHATLAS_BIN=$(CARGO_TARGET_DIR)/release/mechatlas $(NAPARI_VENV)/bin/python -m pytest -q python/tests/test_napari.py
