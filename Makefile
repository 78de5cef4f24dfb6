# One command for each promise of the README. Both set up .venv from nothing when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install test demo bench cargo-test clean navscope

# the package is installed editable: Python edits need no reinstall, a change of the Rust code or of the
# build files rebuilds the extension
$(BIN)/navscope: pyproject.toml Cargo.toml Cargo.lock $(shell find crates src -name '*.rs' 2>/dev/null)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null
	$(BIN)/pip install -e '.[test]'
	touch $(BIN)/navscope

install: $(BIN)/navscope

test: install
	$(BIN)/python -m pytest

demo: install
	$(BIN)/navscope demo --out navscope-demo

# any navscope command through the venv, e.g. make navscope ARGS="report navscope-demo/run"
navscope: install
	$(BIN)/navscope $(ARGS)

cargo-test:
	cargo test -p navscope-core

bench: install
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf target $(VENV) python/navscope/*.so
