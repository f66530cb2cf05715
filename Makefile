# smoke_seg: the README's two commands are `make demo` and `make test`; both install what they
# need first (scripts/setup.sh, idempotent, cached in .cache/).
SHELL := /bin/bash
CARGO ?= cargo

.PHONY: setup demo test test-build lint fuzz bench bench-node bench-int8 bench-soak bench-bombs clean-cache

setup:
	@bash scripts/setup.sh

# The demo installs only what it needs (scripts/demo.sh: cmake/nasm, ONNX Runtime beside the build).
demo:
	@bash scripts/demo.sh

# House style first (rustfmt.toml; clippy with warnings as errors), then every test and a table
# of the slowest (scripts/test.sh).
test: setup lint test-build
	@bash scripts/test.sh

# Every binary the tests run, built once, before `cargo test`, with the feature set it uses
# (`--tests`: the dev-dependencies' features too), so nothing is compiled twice; then the
# DDS-Security twins (another feature set). The tests only find them (tests/src/lib.rs).
test-build: setup
	$(CARGO) build --workspace --bins --tests --examples
	$(CARGO) build --workspace --features smoke_seg_node/security --bin smoke_seg_node_secured --bin smoke_seg_secured

lint:
	@$(CARGO) fmt --version >/dev/null 2>&1 || { echo "rustfmt is missing: rustup component add rustfmt"; exit 1; }
	@$(CARGO) clippy --version >/dev/null 2>&1 || { echo "clippy is missing: rustup component add clippy"; exit 1; }
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	$(CARGO) clippy -p smoke_seg_node --features security --all-targets -- -D warnings

# Every fuzz target under libFuzzer, FUZZ_SECONDS (600) each (scripts/fuzz.sh: nightly,
# cargo-fuzz); `make test` runs a deterministic slice of the same targets (smoke_seg_fuzz/tests).
fuzz: setup
	@bash scripts/fuzz.sh

bench: setup
	$(CARGO) bench -p smoke_seg_msgs --bench cdr

bench-soak: setup
	bash scripts/bench_soak.sh

bench-bombs: setup
	bash scripts/bench_bombs.sh

bench-node: setup
	bash scripts/bench_node.sh

bench-int8: setup
	bash scripts/bench_int8.sh

clean-cache:
	rm -rf .cache
