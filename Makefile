# One command for each promise of the README. Both set up .venv from nothing when it is missing.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install test demo bench cargo-test lint format clean navscope

# the package is installed editable: Python edits need no reinstall, a change of the Rust code or of the
# build files rebuilds the extension. The demo needs the package alone; the tests and the gates add their extras
# (pytest, evo, playwright, ruff, mypy, ...) on top (cargo finds the extension already built).
$(BIN)/navscope: pyproject.toml Cargo.toml Cargo.lock $(shell find crates src -name '*.rs' 2>/dev/null)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip >/dev/null
	$(BIN)/pip install -e .
	touch $(BIN)/navscope

$(VENV)/.dev-extras: $(BIN)/navscope pyproject.toml
	$(BIN)/pip install -e '.[test,lint]'
	touch $(VENV)/.dev-extras

install: $(VENV)/.dev-extras

# one pytest worker per core (pytest-xdist); every test is independent of the others' order and process
test: install
	$(BIN)/python -m pytest -n auto

demo: $(BIN)/navscope
	$(BIN)/navscope demo --out navscope-demo

# any navscope command through the venv, e.g. make navscope ARGS="report navscope-demo/run"
navscope: $(BIN)/navscope
	$(BIN)/navscope $(ARGS)

cargo-test:
	cargo test -p navscope-core

# the quality gates CI runs: Python lint and format, types, Rust format and lints (tests included)
lint: install
	$(BIN)/ruff check python tests benchmarks
	$(BIN)/ruff format --check python tests benchmarks
	$(BIN)/mypy
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings

# rewrite the Python and Rust sources in the project's format
format: install
	$(BIN)/ruff check --fix python tests benchmarks
	$(BIN)/ruff format python tests benchmarks
	cargo fmt --all

bench: install
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf target $(VENV) python/navscope/*.so
