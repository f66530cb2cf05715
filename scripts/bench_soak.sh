#!/usr/bin/env bash
# Soak benchmark: replay the recorded bag 25 times (2025 frames) and report peak RSS after 200
# and after 2000 frames; memory must not grow with the number of frames.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
cargo build --release -p smoke_seg_node -p smoke_seg_train
mkdir -p out/bench
model=out/bench/pidnet_s_untrained.onnx
[ -f "$model" ] || { ./target/release/smoke_seg_train init --variant s --random-bn --seed 1 --out out/bench/s.safetensors >/dev/null;
                     ./target/release/smoke_seg_train export --checkpoint out/bench/s.safetensors --out "$model" >/dev/null; }
out=$(mktemp -d)/soak
./target/release/smoke_seg replay ../shared/bags/figlib_rm_compressed --out "$out" --model "$model" --loops 25 --quiet | tee out/bench/soak.txt
rm -rf "$(dirname "$out")"
