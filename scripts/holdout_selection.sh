#!/usr/bin/env bash
# Issue 28, item 1: how much choosing the best epoch on the validation views flatters the
# figure. The shipped recipe (as scripts/ablate_outside_weight.sh runs it: Lite0 + FPN, outside
# weight 1.0, fp32, 3 epochs, two threads) with 3 of split seed 0's 14 validation views held back
# from selection (`--holdout-views 3`); then the exported best epoch scored once on the 11
# selection views and once on the 3 held-out ones (`eval --split ... [--holdout]`). Resumable:
# run it again. Run folder: $RUNS (default $HOME/smoke_seg_runs/issue28_holdout), outside the
# work tree; in the background: `nohup nice -n 19 bash scripts/holdout_selection.sh &`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=${BIN:-target/debug/smoke_seg_train}
DATA=../shared/data
AFM=$DATA/afm
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_holdout}
SEEDS=${SEEDS:-0}
mkdir -p "$RUNS"
for seed in $SEEDS; do
  out=$RUNS/holdout3_seed$seed
  [[ -f $out/model.onnx ]] || "$BIN" train --variant lite0 --pretrained .cache/pretrained/efficientnet-lite0.safetensors \
    --boxes "$AFM/boxes" --images "$AFM/images" --views "$AFM/views.csv" --human-masks "$DATA/masks" \
    --batch-size 8 --lr 1e-3 --crop 320x416 --anchored 0.75 \
    --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 --outside-weight 1.0 \
    --best-by detector --freeze-to-stride 4 --precision fp32 --precise-bn 4 --max-val 221 --threads 2 \
    --seed "$seed" --split-seed 0 --holdout-views 3 --epochs 3 --out "$out" --resume > "$out.log" 2>&1
  for which in selection holdout; do
    flag=(); [[ $which == holdout ]] && flag=(--holdout)
    "$BIN" eval --model "$out/model.onnx" --images "$AFM/images" --images "$DATA/masks/images" \
      --masks "$DATA/masks/masks" --index "$DATA/masks/index.csv" --split "$out/split.json" --views "$AFM/views.csv" \
      "${flag[@]}" --size 480x640 --json "$out/eval_$which.json" > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(sys.argv[2], 'views: mIoU', round(r['miou'],4), 'over', r['n_images'], 'images, precision', round(r['precision'],3), 'recall', round(r['recall'],3))" "$out/eval_$which.json" "$which"
  done
done
