#!/usr/bin/env bash
# The README's main job. It grows with the project; today (before the node and the trained
# model land) it shows the model half end to end:
#   1. PIDNet parameter counts against the reference table;
#   2. a PIDNet-S checkpoint (random initialisation, calibrated BatchNorm statistics);
#   3. its ONNX export (BatchNorm folded, opset 17, metadata), written to out/;
#   4. tch against ONNX Runtime on that export, same input, 2 threads.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
cargo build --release -p smoke_seg_train
bin=./target/release/smoke_seg_train
mkdir -p out
$bin params
$bin init --variant s --random-bn --seed 1 --out out/pidnet_s_random.safetensors
$bin export --checkpoint out/pidnet_s_random.safetensors --out out/pidnet_s_random.onnx
$bin bench --variant s --sizes 576x1024,1080x1920 --threads 2 --iterations 5 --json out/bench_pidnet_s.json
echo "demo: model in out/pidnet_s_random.onnx, timings in out/bench_pidnet_s.json"
