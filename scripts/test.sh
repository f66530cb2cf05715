#!/usr/bin/env bash
# `make test`'s last step: every test, then a table of the slowest tests and their seconds.
# The binaries the tests run were built by `make test-build` (the same feature set as this
# `cargo test`, and the same RUSTC_WORKSPACE_WRAPPER, the Makefile's linting compiler), so cargo
# compiles nothing here: the log's "Compiling" count is printed to show it. Run alone, without
# that variable, cargo first recompiles the workspace's crates.
# Per-test seconds come from libtest's --report-time, which stable Rust gives only to a test
# binary that runs with RUSTC_BOOTSTRAP=1: it is set through cargo's runner for the test
# executables alone, so the compiler and cargo's fingerprints never see it.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
CARGO="${CARGO:-cargo}"
log=target/test-log.txt
table=target/test-times.md
mkdir -p target
host="$(rustc -vV | sed -n 's/^host: //p')"
runner_var="CARGO_TARGET_$(echo "$host" | tr 'a-z-' 'A-Z_')_RUNNER"
export "$runner_var"="env RUSTC_BOOTSTRAP=1"
started=$(date +%s)
[ -n "${RUSTC_WORKSPACE_WRAPPER:-}" ] || echo "test.sh: RUSTC_WORKSPACE_WRAPPER is unset (make test sets it): the workspace's crates are compiled again" >&2
run_tests() {
  local rc=0
  "$CARGO" test --workspace --no-fail-fast --lib --bins --tests -- -Z unstable-options --report-time || rc=1
  "$CARGO" test --workspace --no-fail-fast --doc || rc=1
  return "$rc"
}
set +e
run_tests 2>&1 | tee "$log"
rc=${PIPESTATUS[0]}
set -e
compiled=$(grep -c '^ *Compiling ' "$log" || true)
{
  echo "# The slowest tests"
  echo
  echo "Seconds each test took (libtest --report-time), from \`make test\` on $(date -u +%Y-%m-%d);"
  echo "the whole test step took $(( $(date +%s) - started )) s. Crates compiled by \`cargo test\`: $compiled."
  echo
  echo "| seconds | test binary | test |"
  echo "|---:|---|---|"
  awk '
    /Running (unittests )?[^ ]+/ { bin = $0; sub(/.*Running (unittests )?/, "", bin); sub(/ .*/, "", bin) }
    /^test .* \.\.\. (ok|FAILED|ignored).*<[0-9.]+s>$/ {
      t = $0; sub(/.*</, "", t); sub(/s>$/, "", t)
      name = $0; sub(/^test /, "", name); sub(/ \.\.\. .*/, "", name)
      printf "%s\t%s\t%s\n", t, bin, name
    }' "$log" | sort -t$'\t' -k1,1 -g -r | awk 'NR <= 20' | awk -F'\t' '{ printf "| %.1f | %s | %s |\n", $1, $2, $3 }'
} > "$table"
echo
cat "$table"
echo "(also in $table; docs/test_times.md keeps a measured copy)"
exit "$rc"
