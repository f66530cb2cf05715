#!/usr/bin/env bash
# make fuzz: every fuzz target of smoke_seg_fuzz under libFuzzer (cargo-fuzz, nightly Rust,
# AddressSanitizer), FUZZ_SECONDS each (default 600), FUZZ_JOBS at a time (default 2), memory
# capped (-rss_limit_mb 2048, -malloc_limit_mb 1024), starting from the seeds
# (smoke_seg_fuzz/src/seeds.rs), the regression cases and the corpus kept in .cache/fuzz/.
# Writes target/fuzz-report.md (cases run, corpus size, crashes per target) and exits non-zero
# when a target crashed; its input is in smoke_seg_fuzz/fuzz/artifacts/<target>/.
# FUZZ_TARGETS="bag raw_image" runs some; FUZZ_SANITIZER=none skips ASan (faster).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
seconds="${FUZZ_SECONDS:-600}"
jobs="${FUZZ_JOBS:-2}"
sanitizer="${FUZZ_SANITIZER:-address}"

bash scripts/setup.sh demo   # cmake and nasm: libjpeg-turbo's build
if ! rustup run nightly rustc --version >/dev/null 2>&1; then
  echo "make fuzz needs a nightly Rust toolchain (cargo-fuzz's sanitizer flags): rustup toolchain install nightly" >&2
  exit 1
fi
export PATH="$root/.cache/cargo-fuzz/bin:$PATH"
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "[fuzz] installing cargo-fuzz into .cache/cargo-fuzz"
  cargo install --locked cargo-fuzz@0.13.1 --root "$root/.cache/cargo-fuzz"
fi
fuzz_dir="$root/smoke_seg_fuzz/fuzz"
[ -f "$fuzz_dir/Cargo.lock" ] || cp "$root/Cargo.lock" "$fuzz_dir/Cargo.lock"

cargo run --quiet -p smoke_seg_fuzz --example write_seeds -- "$root/.cache/fuzz/seeds"
targets="${FUZZ_TARGETS:-$(cargo run --quiet -p smoke_seg_fuzz --example write_seeds -- --list | tr '\n' ' ')}"
echo "[fuzz] building $targets(sanitizer: $sanitizer)"
cargo +nightly fuzz build --fuzz-dir "$fuzz_dir" -s "$sanitizer" -O

logs="$root/target/fuzz-logs"
mkdir -p "$logs"
run_one() {
  local t="$1" corpus="$root/.cache/fuzz/corpus/$1"
  mkdir -p "$corpus" "$root/smoke_seg_fuzz/regressions/$t"
  cargo +nightly fuzz run --fuzz-dir "$fuzz_dir" -s "$sanitizer" -O "$t" "$corpus" \
    "$root/.cache/fuzz/seeds/$t" "$root/smoke_seg_fuzz/regressions/$t" -- \
    -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=20 \
    -print_final_stats=1 >"$logs/$t.log" 2>&1
}
failed=()
running=0
declare -A pid_of
for t in $targets; do
  echo "[fuzz] $t for ${seconds}s (log: target/fuzz-logs/$t.log)"
  run_one "$t" & pid_of[$t]=$!
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then wait -n || true; running=$((running - 1)); fi
done
for t in $targets; do
  wait "${pid_of[$t]}" || failed+=("$t")
done

report="$root/target/fuzz-report.md"
{
  echo "| target | seconds | cases run | corpus | crashes |"
  echo "|---|---|---|---|---|"
  for t in $targets; do
    runs="$(grep -o 'stat::number_of_executed_units: [0-9]*' "$logs/$t.log" | tail -1 | awk '{print $2}')"
    corpus="$(ls "$root/.cache/fuzz/corpus/$t" | wc -l)"
    crashes="$(ls "$fuzz_dir/artifacts/$t" 2>/dev/null | wc -l)"
    echo "| $t | $seconds | ${runs:-?} | $corpus | $crashes |"
  done
} >"$report"
cat "$report"
if [ "${#failed[@]}" -gt 0 ]; then
  echo "[fuzz] crashed: ${failed[*]} (inputs in smoke_seg_fuzz/fuzz/artifacts/; logs in target/fuzz-logs/)" >&2
  exit 1
fi
