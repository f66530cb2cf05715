#!/usr/bin/env bash
# int8 against fp32 in ONNX Runtime alone, one run, same input, same machine, 2 threads: the
# shipped Lite0+FPN model (models/lite0_fpn_smoke.onnx and .int8.onnx) and a PIDNet-S (random
# weights, exported both ways, int8 calibrated on the wc scene's frames) at 576x1024 and
# 1080x1920. The two precisions alternate, ROUNDS rounds of ITERATIONS frames each; the figure
# is the median frame time over all rounds. Writes out/bench/int8.json. MODELS=lite0 measures the
# shipped model alone (no PIDNet-S export, so no release build of smoke_seg_train).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
ROUNDS=${ROUNDS:-3}
ITERATIONS=${ITERATIONS:-8}
cal=../shared/data/figlib/20190925_FIRE_wc-s-mobo-c
[ -d "$cal" ] || { echo "bench_int8: $cal is absent (see README, Data)"; exit 1; }
MODELS=${MODELS:-lite0 pidnet_s}
cargo build --release -p smoke_seg_infer --example infer_bench
mkdir -p out/bench
pairs=("lite0:models/lite0_fpn_smoke.onnx:models/lite0_fpn_smoke.int8.onnx")
if [[ " $MODELS " == *" pidnet_s "* ]]; then
  cargo build --release -p smoke_seg_train
  train=./target/release/smoke_seg_train
  $train init --variant s --random-bn --seed 1 --no-aux --out out/bench/pidnet_s_random.safetensors >/dev/null
  $train export --checkpoint out/bench/pidnet_s_random.safetensors --out out/bench/pidnet_s_fp32.onnx >/dev/null
  $train export --checkpoint out/bench/pidnet_s_random.safetensors --out out/bench/pidnet_s_int8.onnx \
    --precision int8 --calibration "$cal" >/dev/null
  pairs+=("pidnet_s:out/bench/pidnet_s_fp32.onnx:out/bench/pidnet_s_int8.onnx")
fi
[[ " $MODELS " == *" lite0 "* ]] || pairs=("${pairs[@]:1}")
py=.cache/venv/bin/python
lines=()
for pair in "${pairs[@]}"; do
  IFS=: read -r name fp32 int8 <<<"$pair"
  for size in 576x1024 1080x1920; do
    h=${size%x*}; w=${size#*x}
    for round in $(seq "$ROUNDS"); do
      for prec in fp32 int8; do
        model=$fp32; [ "$prec" = int8 ] && model=$int8
        r=$(./target/release/examples/infer_bench "$model" "$h" "$w" "$ITERATIONS" 2)
        lines+=("{\"model\": \"$name\", \"precision\": \"$prec\", \"size\": \"$size\", \"round\": $round, \"run\": $r}")
      done
    done
  done
done
printf '%s\n' "${lines[@]}" | "$py" -c '
import json, statistics, sys
rows = [json.loads(l) for l in sys.stdin]
out = []
for model in dict.fromkeys(r["model"] for r in rows):
    for size in dict.fromkeys(r["size"] for r in rows):
        ms = {p: statistics.median(r["run"]["median_ms"] for r in rows
                                   if (r["model"], r["size"], r["precision"]) == (model, size, p)) for p in ("fp32", "int8")}
        f32, i8 = ms["fp32"], ms["int8"]
        out.append({"model": model, "size": size, "fp32_ms": f32, "int8_ms": i8, "speedup": f32 / i8})
        print(f"{model:9s} {size:>9s}: fp32 {f32:7.1f} ms, int8 {i8:7.1f} ms, int8 is {f32 / i8:.2f}x")
json.dump({"rounds": rows, "summary": out}, open("out/bench/int8.json", "w"), indent=1)
'
