#!/usr/bin/env bash
# Issue 28, item 2: the other suspects for the missed white plumes, one setting changed from the
# recipe of scripts/ablation_common.sh (Lite0 + FPN, outside weight 1.0, split seed 0) per arm:
#   pairwise_off   --pairwise-weight 0      (the colour-affinity term off)
#   pairwise_t05   --pairwise-threshold 0.5 (only pairs more alike than BoxInst's 0.3 tie labels)
#   negatives_0    --negative-share 0       (no smokeless frames)
#   negatives_05   --negative-share 0.5     (three times the recipe's share)
#   whole          --crop full              (whole 480x640 frames instead of 320x416 crops)
# compared with the outside-weight ablation's 1.0 arms (scripts/ablate_outside_weight.sh, the
# recipe itself; seeds 0 and 1: best whole-frame mIoU 0.309, 0.258). ARMS and SEEDS (default
# "0 1") choose; seed 0 of every arm first. Resumable: run it again. Run folder: $RUNS (default
# $HOME/smoke_seg_runs/issue28_boxsup), outside the work tree; in the background:
# `nohup nice -n 19 bash scripts/ablate_boxsup.sh &` (about 35 min an arm here when nothing else
# runs; `whole` longer: a whole frame holds 2.3 times the pixels of a crop).
SEEDS=${SEEDS:-0 1}
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_boxsup}
ARMS=${ARMS:-pairwise_off pairwise_t05 negatives_0 negatives_05 whole}
mkdir -p "$RUNS"
for seed in $SEEDS; do
  for arm in $ARMS; do
    lite_recipe lite0 1.0 "$seed"
    case $arm in
      pairwise_off) RECIPE+=(--pairwise-weight 0) ;;
      pairwise_t05) RECIPE+=(--pairwise-threshold 0.5) ;;
      negatives_0) set_flag --negative-share 0 ;;
      negatives_05) set_flag --negative-share 0.5 ;;
      whole) set_flag --crop full ;;
      *) echo "ablate_boxsup: unknown arm $arm" >&2; exit 1 ;;
    esac
    out=$RUNS/${arm}_seed$seed
    "$BIN" "${RECIPE[@]}" --out "$out" --resume > "$out.log" 2>&1
  done
done
