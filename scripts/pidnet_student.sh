#!/usr/bin/env bash
# Issue 28, item 5: the method's PIDNet-S student back, distilled at whole 480x640 frames from the
# best teacher measured (docs/teachers.md: the Lite0 + FPN box-supervised network with `teach
# --tta --colour 1`, 0.511 mIoU on the validation views), for hours in the background.
#
#   1. the teacher: the recipe of scripts/issue28_common.sh (Lite0 + FPN, outside weight 1.0,
#      seed 1, split seed 0), the checkpoint the teacher figure was measured on; kept when its
#      run folder is there (scripts/ablate_outside_weight.sh with SEEDS=1 writes the same one);
#   2. its masks for every image (`teach --tta --colour 1 --window 320`, resumable) and their
#      teacher-report on the validation views;
#   3. PIDNet-S from scratch on those masks: the recipe of the shipped PIDNet-S
#      (models/pidnet_s_smoke.md: the method's four-term loss, batch 8, AdamW lr 1.5e-3 poly,
#      BAS over the selected pixels, the reference's head init, PreciseBN) with the shipped
#      default's split (split seed 0), the wc scene's smokeless frames as negatives, all 221
#      validation images, fp32, and a long schedule (STUDENT_EPOCHS, poly over all of them);
#   4. its hours curve (validation mIoU against cumulative training hours).
#
# Resumable at each stage (the student's state is saved every 10 minutes within an epoch, `train
# --checkpoint-minutes`): run it again. Run folder: $RUNS (default
# $HOME/smoke_seg_runs/issue28_pidnet), outside the work tree; in the background:
# `nohup nice -n 19 bash scripts/pidnet_student.sh &`.
source "$(dirname "${BASH_SOURCE[0]}")/issue28_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_pidnet}
TEACHER_RUN=${TEACHER_RUN:-$HOME/smoke_seg_runs/issue28_outside/outside_1.0_seed1}
STUDENT_EPOCHS=${STUDENT_EPOCHS:-26}
mkdir -p "$RUNS"

if [[ ! -f $TEACHER_RUN/model.onnx ]]; then
  lite_recipe lite0 1.0 1
  mkdir -p "$(dirname "$TEACHER_RUN")"
  "$BIN" "${RECIPE[@]}" --out "$TEACHER_RUN" --resume > "$TEACHER_RUN.log" 2>&1
fi

masks=$RUNS/teacher_masks
"$BIN" teach --teacher boxsup --checkpoint "$TEACHER_RUN/best.safetensors" --window 320 --tta --colour 1 \
  --boxes "$AFM/boxes" --images "$AFM/images" --out "$masks"
[[ -f $RUNS/teacher_report.json ]] || "$BIN" teacher-report --masks-dir "$masks" --human "$DATA/masks" \
  --split "$TEACHER_RUN/split.json" --views "$AFM/views.csv" \
  --json "$RUNS/teacher_report.json" --gallery "$RUNS/teacher_gallery.png"

student=$RUNS/student_s
"$BIN" train --variant s --images "$AFM/images" --masks "$masks" --views "$AFM/views.csv" \
  --epochs "$STUDENT_EPOCHS" --batch-size 8 --lr 1.5e-3 --crop full --bas-norm selected \
  --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 \
  --human-masks "$DATA/masks" --max-val 221 --precise-bn 4 --head-init reference --precision fp32 \
  --threads 2 --seed 0 --split-seed 0 --out "$student" --resume > "$student.log" 2>&1
"$BIN" hours-curve --run "PIDNet-S=$student" --column val_miou_human --out "$RUNS/hours_curve.png"
