#!/usr/bin/env bash
# Issue 28, item 1: how much choosing the best epoch on the validation views flatters the
# figure. The recipe of scripts/ablation_common.sh (outside weight 1.0) with 3 of split seed 0's
# 14 validation views held back from selection (`--holdout-views 3`); then the exported best
# epoch scored once on the 11 selection views and once on the 3 held-out ones (`eval --split
# ... [--holdout]`). Resumable: run it again. Run folder: $RUNS (default
# $HOME/smoke_seg_runs/issue28_holdout), outside the work tree; in the background:
# `nohup nice -n 19 bash scripts/holdout_selection.sh &`.
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_holdout}
mkdir -p "$RUNS"
for seed in $SEEDS; do
  out=$RUNS/holdout3_seed$seed
  lite_recipe lite0 1.0 "$seed"
  [[ -f $out/model.onnx ]] || "$BIN" "${RECIPE[@]}" --holdout-views 3 --out "$out" --resume > "$out.log" 2>&1
  for which in selection holdout; do
    flag=(); [[ $which == holdout ]] && flag=(--holdout)
    "$BIN" eval --model "$out/model.onnx" --images "$AFM/images" --images "$DATA/masks/images" \
      --masks "$DATA/masks/masks" --index "$DATA/masks/index.csv" --split "$out/split.json" --views "$AFM/views.csv" \
      "${flag[@]}" --size 480x640 --json "$out/eval_$which.json" > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(sys.argv[2], 'views: mIoU', round(r['miou'],4), 'over', r['n_images'], 'images, precision', round(r['precision'],3), 'recall', round(r['recall'],3))" "$out/eval_$which.json" "$which"
  done
done
