# Sourced by the ablation run scripts (scripts/ablate_outside_weight.sh,
# scripts/holdout_selection.sh, scripts/ablate_encoder.sh): the paths, and the shipped Lite0 + FPN recipe as those runs
# train it (scripts/train_default_model.sh, stage lite0, but fp32: this project's 2-core AMD
# machine has no native bf16, which the shipped recipe used; a 3-epoch schedule; two threads;
# split seed 0, the shipped split).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
BIN=${BIN:-target/debug/smoke_seg_train}
DATA=../shared/data
AFM=$DATA/afm
SEEDS=${SEEDS:-0}
# lite_recipe VARIANT OUTSIDE_WEIGHT SEED: sets RECIPE to the train command (without --out) for
# EfficientNet-VARIANT (lite0, the shipped encoder; lite1, lite2) + FPN; EPOCHS (default 3) the
# schedule's length.
lite_recipe() {
  RECIPE=(train --variant "$1" --pretrained ".cache/pretrained/efficientnet-$1.safetensors"
    --boxes "$AFM/boxes" --images "$AFM/images" --views "$AFM/views.csv" --human-masks "$DATA/masks"
    --batch-size 8 --lr 1e-3 --crop 320x416 --anchored 0.75
    --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 --outside-weight "$2"
    --best-by detector --freeze-to-stride 4 --precision fp32 --precise-bn 4 --max-val 221 --threads 2
    --seed "$3" --split-seed 0 --epochs "${EPOCHS:-3}")
}
# set_flag FLAG VALUE: replaces the value after FLAG in RECIPE (an arm that changes one setting).
set_flag() {
  local i
  for i in "${!RECIPE[@]}"; do
    if [[ ${RECIPE[$i]} == "$1" ]]; then RECIPE[i + 1]=$2; return 0; fi
  done
  echo "set_flag: $1 is not in the recipe" >&2
  return 1
}
