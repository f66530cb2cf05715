#!/usr/bin/env bash
# Node benchmark: end-to-end throughput over DDS (rclpy/Fast DDS peer streaming the 1920x1080
# JPEG frames of ../shared/bags/figlib_rm_compressed at 1.25x the model's own rate) against ONNX
# Runtime inference alone, at the same model input sizes, in one run. Release builds; 2 ONNX
# Runtime threads; the default model (MODEL= to choose another). The peer runs on the same
# machine (its CPU counts against the node).
# Runs in a private loopback-only network namespace. Writes out/bench_node.json.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
bag=../shared/bags/figlib_rm_compressed
[ -d "$bag" ] || { echo "bench_node: $bag is absent (see README, Data)"; exit 1; }
cargo build --release --workspace --bins --examples
mkdir -p out/bench
# the node's default model (the embedded fp32 one; MODEL=models/lite0_fpn_smoke.int8.onnx for int8)
model=${MODEL:-models/lite0_fpn_smoke.onnx}
py=.cache/venv/bin/python
# the model's own size rule (smoke_seg.size_multiple): the full-frame leg is 1080x1920 rounded
# up to it (1088x1920 for Lite0's 32), a size the node accepts
multiple=$("$py" -c 'import onnx, sys; m = onnx.load(sys.argv[1], load_external_data=False)
print(next(p.value for p in m.metadata_props if p.key == "smoke_seg.size_multiple"))' "$model")
up() { echo $(( ($1 + multiple - 1) / multiple * multiple )); }
results=()
for size in "$(up 576)x$(up 1024)" "$(up 1080)x$(up 1920)"; do
  h=${size%x*}; w=${size#*x}
  alone=$(./target/release/examples/infer_bench "$model" "$h" "$w" 20 2)
  # send a little faster than the model alone can go, so the node never waits for input
  rate=$(echo "$alone" | "$py" -c 'import json,sys; print(round(1.25 * json.load(sys.stdin)["fps"], 2))')
  node=$(PYTHONUNBUFFERED=1 timeout --signal=KILL 180 unshare -n "$py" tests/py/bench_peer.py \
      --node ./target/release/smoke_seg_node \
      --node-args "-p model_path:=$PWD/$model -p input_height:=$h -p input_width:=$w -p image_topics:=[] -p compressed_topics:=[/camera/image_raw/compressed] -p threads:=2" \
      --bag "$bag" --rate "$rate" --seconds 40 --warmup 8 --log out/bench/node_$size.log | tail -n 1)
  echo "$size: ONNX Runtime alone $alone; node over DDS $node"
  results+=("{\"size\": \"$size\", \"ort_alone\": $alone, \"node\": $node}")
done
(IFS=,; echo "[${results[*]}]") > out/bench_node.json
$py - <<'PY'
import json
for r in json.load(open("out/bench_node.json")):
    a, n = r["ort_alone"], r["node"]
    print(f'{r["size"]}: ORT alone {a["fps"]:.2f} fps ({a["median_ms"]:.0f} ms median); node {n["fps"]:.2f} fps, '
          f'ratio {n["fps"] / a["fps"]:.2f}; latency p50 {n["latency_p50_ms"]:.0f} ms, p99 {n["latency_p99_ms"]:.0f} ms')
    stages = n.get("stage_p50_ms", {})
    print("  where a frame's time goes (median of the node's /diagnostics): "
          + ", ".join(f"{k} {v:.0f} ms" for k, v in stages.items()))
PY
