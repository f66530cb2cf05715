#!/usr/bin/env bash
# Issue 28, item 2: the outside-box BCE weight of box supervision (1.0, the shipped recipe,
# against 0.25), the recipe of scripts/ablation_common.sh otherwise, seed 0 and split seed 0,
# the arms one after the other (a checkpoint is written at each epoch's end; an epoch a session
# end cuts short is lost, and one arm at a time finishes its epochs sooner). Resumable: run it
# again. Run folder: $RUNS (default $HOME/smoke_seg_runs/issue28_outside), outside the work tree;
# run it in the background: `nohup nice -n 19 bash scripts/ablate_outside_weight.sh &`.
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_outside}
mkdir -p "$RUNS"
arm() {
  local out=$RUNS/outside_$1_seed$2
  lite_recipe lite0 "$1" "$2"
  "$BIN" "${RECIPE[@]}" --out "$out" --resume > "$out.log" 2>&1
}
for seed in $SEEDS; do
  arm 1.0 "$seed"
  arm 0.25 "$seed"
done
