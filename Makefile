# smoke_seg: the README's two commands are `make demo` and `make test`; both install what they
# need first (scripts/setup.sh, idempotent, cached in .cache/).
SHELL := /bin/bash
CARGO ?= cargo

.PHONY: setup demo test bench bench-node bench-soak clean-cache

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	$(CARGO) test --workspace --no-fail-fast 2>&1

bench: setup
	$(CARGO) bench -p smoke_seg_msgs --bench cdr

bench-soak: setup
	bash scripts/bench_soak.sh

bench-node: setup
	bash scripts/bench_node.sh

clean-cache:
	rm -rf .cache
