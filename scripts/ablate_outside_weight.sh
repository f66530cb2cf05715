#!/usr/bin/env bash
# Issue 28, item 2: the outside-box BCE weight of box supervision (1.0, the shipped recipe,
# against 0.25), Lite0 + FPN, the shipped recipe otherwise (scripts/train_default_model.sh, stage
# lite0), seed 0 and split seed 0 (the shipped split), a 3-epoch schedule, fp32 (this project's
# 2-core AMD machine has no native bf16, which the shipped recipe used), two threads, the arms one
# after the other (a checkpoint is written at each epoch's end; an epoch a session end cuts short
# is lost, and one arm at a time finishes its epochs sooner). Resumable: run it again.
# Run folder: $RUNS (default $HOME/smoke_seg_runs/issue28_outside), outside the work tree;
# run it in the background: `nohup nice -n 19 bash scripts/ablate_outside_weight.sh &`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=${BIN:-target/debug/smoke_seg_train}
DATA=../shared/data
AFM=$DATA/afm
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_outside}
SEEDS=${SEEDS:-0}
mkdir -p "$RUNS"
arm() {
  local w=$1 seed=$2 out=$RUNS/outside_$1_seed$2
  "$BIN" train --variant lite0 --pretrained .cache/pretrained/efficientnet-lite0.safetensors \
    --boxes "$AFM/boxes" --images "$AFM/images" --views "$AFM/views.csv" --human-masks "$DATA/masks" \
    --batch-size 8 --lr 1e-3 --crop 320x416 --anchored 0.75 \
    --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 --outside-weight "$w" \
    --best-by detector --freeze-to-stride 4 --precision fp32 --precise-bn 4 --max-val 221 --threads 2 \
    --seed "$seed" --split-seed 0 --epochs 3 --out "$out" --resume > "$out.log" 2>&1
}
for seed in $SEEDS; do
  arm 1.0 "$seed"
  arm 0.25 "$seed"
done
