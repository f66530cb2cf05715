#!/usr/bin/env bash
# Issue 28, item 3: the encoder unfrozen at whole 480x640 frames after the first epochs, with a
# lower encoder learning rate. The recipe of scripts/ablation_common.sh (Lite0 + FPN, outside
# weight 1.0, split seed 0) on a 5-epoch schedule: epochs 1-3 as the ablation runs train them
# (320x416 crops, stem and stages to stride 4 frozen), then epochs 4-5 on whole frames with the
# whole encoder training at 0.1 x the learning rate (`--crop-schedule 4:full --unfreeze-from 4
# --encoder-lr-scale 0.1`). Seeds: SEEDS (default "0 1"). Resumable: run it again. Run folder:
# $RUNS (default $HOME/smoke_seg_runs/issue28_unfreeze), outside the work tree; in the
# background: `nohup nice -n 19 bash scripts/unfreeze_encoder.sh &`.
SEEDS=${SEEDS:-0 1}
EPOCHS=5
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_unfreeze}
mkdir -p "$RUNS"
for seed in $SEEDS; do
  out=$RUNS/lite0_unfreeze4_seed$seed
  lite_recipe lite0 1.0 "$seed"
  "$BIN" "${RECIPE[@]}" --crop-schedule 4:full --unfreeze-from 4 --encoder-lr-scale 0.1 \
    --out "$out" --resume > "$out.log" 2>&1
done
