# The two commands of the README. Both install what is missing first (scripts/setup.sh).
#   make demo   the whole pipeline on the bundled scene → ./mechatlas-demo/
#   make test   the whole test suite (what .ci/run calls)
# One release profile for everything: tests run optimised numerics and share one dependency build.
export CARGO_TARGET_DIR ?= $(HOME)/.cache/mechatlas-target
export CARGO_INCREMENTAL = 0

.PHONY: demo test
demo:
	bash scripts/setup.sh
	cargo run --release --locked --quiet -- demo

test:
	bash scripts/setup.sh --python
	MECHATLAS_PYTHON=$(CURDIR)/comparisons/.venv/bin/python cargo test --release --locked
