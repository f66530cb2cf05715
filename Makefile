# smoke_seg: the README's two commands are `make demo` and `make test`; both install what they
# need first (scripts/setup.sh, idempotent, cached in .cache/).
SHELL := /bin/bash
CARGO ?= cargo

.PHONY: setup setup-native demo test test-build fmt structure lint fuzz bench bench-node bench-int8 bench-soak bench-bombs clean-cache

# `make test` compiles the workspace's own crates with clippy-driver (scripts/clippy-rustc:
# clippy's lints, warnings as errors), so its one build of the tests is also the lint that
# `make lint` runs on a check build: no second compilation of the dependency tree. The wrapper is
# part of cargo's fingerprint, so the test build and `cargo test` must both have it (a plain
# `cargo test` afterwards recompiles the workspace's crates, not their dependencies).
test test-build: export RUSTC_WORKSPACE_WRAPPER := $(CURDIR)/scripts/clippy-rustc

setup:
	@bash scripts/setup.sh

# What the build needs (Debian packages, libtorch, ONNX Runtime): the first half of `setup`.
setup-native:
	@bash scripts/setup.sh native

# The demo installs only what it needs (scripts/demo.sh: cmake/nasm, ONNX Runtime beside the build).
demo:
	@bash scripts/demo.sh

# House style first (rustfmt.toml), then the linted test build, with the set-up's other half
# (the Python peers, the ImageNet weights, the colcon build: `setup.sh peers`, which the build
# does not need) beside it, its log in target/setup-peers.log; then every test and a table of
# the slowest (scripts/test.sh).
test: setup-native fmt structure
	@mkdir -p target; bash scripts/setup.sh peers > target/setup-peers.log 2>&1 & peers=$$!; \
	$(MAKE) --no-print-directory test-build; built=$$?; \
	wait $$peers; ready=$$?; cat target/setup-peers.log; \
	[ $$ready = 0 ] || { echo "make test: scripts/setup.sh peers failed (its log above)"; exit 1; }; \
	[ $$built = 0 ] && bash scripts/test.sh

# Every target `cargo clippy --all-targets` lints (the bench too) and every binary the tests run,
# built once, before `cargo test`, with the feature set it uses (`--all-targets`: the
# dev-dependencies' features too), so nothing is compiled twice; then the DDS-Security twins
# (another feature set: the node's library and the twins linted with `security` on; it compiles
# smoke_seg_msgs, smoke_seg_infer and smoke_seg_node again, since smoke_seg_msgs implements
# ros2-client's Message and `security` changes ros2-client). The tests only find the binaries
# (tests/src/lib.rs).
test-build: setup-native
	@$(CARGO) clippy --version >/dev/null 2>&1 || { echo "clippy is missing: rustup component add clippy"; exit 1; }
	$(CARGO) build --workspace --all-targets
	$(CARGO) build --workspace --features smoke_seg_node/security --bin smoke_seg_node_secured --bin smoke_seg_secured

fmt:
	@$(CARGO) fmt --version >/dev/null 2>&1 || { echo "rustfmt is missing: rustup component add rustfmt"; exit 1; }
	$(CARGO) fmt --all -- --check

# The house's structure: no import circle between a crate's modules, no non-test file over 700
# lines (scripts/check_structure.py; functions over 80 lines are clippy's, clippy.toml).
structure:
	@python3 scripts/check_structure.py

# The lint alone, on a check build (no code generated): what `make test`'s build enforces.
lint: fmt structure
	@$(CARGO) clippy --version >/dev/null 2>&1 || { echo "clippy is missing: rustup component add clippy"; exit 1; }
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
