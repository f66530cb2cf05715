#!/usr/bin/env bash
# Issue 28, item 3: more capacity, EfficientNet-Lite1 and -Lite2 + FPN, the recipe of
# scripts/ablation_common.sh otherwise (outside weight 1.0, the same seeds and split as the
# outside-weight ablation's Lite0 arms), one encoder after the other. Needs their ImageNet weights:
# `SMOKE_SEG_PRETRAINED="lite0 lite1 lite2" scripts/setup.sh`. Resumable: run it again. Run
# folder: $RUNS (default $HOME/smoke_seg_runs/issue28_encoder), outside the work tree; in the
# background: `nohup nice -n 19 bash scripts/ablate_encoder.sh &`.
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_encoder}
ENCODERS=${ENCODERS:-lite1 lite2}
mkdir -p "$RUNS"
for seed in $SEEDS; do
  for v in $ENCODERS; do
    [[ -f .cache/pretrained/efficientnet-$v.safetensors ]] || {
      echo "ablate_encoder: no .cache/pretrained/efficientnet-$v.safetensors: run SMOKE_SEG_PRETRAINED=\"lite0 lite1 lite2\" scripts/setup.sh" >&2
      exit 1
    }
    out=$RUNS/${v}_seed$seed
    lite_recipe "$v" 1.0 "$seed"
    "$BIN" "${RECIPE[@]}" --out "$out" --resume > "$out.log" 2>&1
  done
done
