# Developer entry points. `make test` is the one command CI runs (see .ci/run and README).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
# Test installs build the extension with the dev profile (optimised dependencies), sharing
# artefacts with `cargo test`; `make release` builds the optimised wheel.
export MATURIN_PEP517_ARGS ?= --profile dev

.PHONY: venv install lint rust-test py-test test demo bench bench-long wheel wheel-check clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

venv: $(BIN)/python

install: venv
	$(BIN)/pip install --quiet -e '.[test,ros,cluster,view]'

lint: install
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy
	$(BIN)/python -m mypy.stubtest gtslam._core --allowlist scripts/stubtest-allowlist.txt

rust-test:
	cargo test --workspace --exclude gtslam_py
	cargo build --workspace --exclude gtslam_py --benches

py-test: install
	$(BIN)/pytest

test: lint rust-test py-test

demo: venv
	MATURIN_PEP517_ARGS= $(BIN)/pip install --quiet -e .
	$(BIN)/gtslam demo --out gtslam-demo

bench: venv
	MATURIN_PEP517_ARGS= $(BIN)/pip install --quiet -e '.[test,ros,cluster,view]'
	cargo bench --workspace
	$(BIN)/pytest benches/python --benchmark-enable --benchmark-only

# The long-run benchmark (issue 7): 10 000 frames in 20 sessions plus the paper-profile
# comparison, rendered on the fly; about 30 minutes on 2 cores. Writes gtslam-bench/bench.md.
bench-long: venv
	MATURIN_PEP517_ARGS= $(BIN)/pip install --quiet -e .
	$(BIN)/gtslam bench --out gtslam-bench

wheel: venv
	$(BIN)/maturin build --release --out dist

wheel-check:
	scripts/check_wheel.sh

clean:
	cargo clean
	rm -rf $(VENV) dist python/gtslam/*.so
