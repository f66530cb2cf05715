#!/usr/bin/env bash
# Issue 28, item 5: the method's PIDNet-S student back, distilled at whole 480x640 frames from the
# best teacher measured (docs/teachers.md: the Lite0 + FPN box-supervised network with `teach
# --tta --colour 1`, 0.511 mIoU on the validation views), for hours in the background.
#
#   1. the teacher: the recipe of scripts/ablation_common.sh (Lite0 + FPN, outside weight 1.0,
#      seed 1, split seed 0), the checkpoint the teacher figure was measured on; kept when its
#      run folder is there (scripts/ablate_outside_weight.sh with SEEDS=1 writes the same one);
#   2. its masks for every image (`teach --tta --colour 1 --window 320`, resumable) and their
#      teacher-report on the validation views;
#   3. PIDNet-S from scratch on those masks: the recipe of the shipped PIDNet-S
#      (models/pidnet_s_smoke.md: the method's four-term loss, batch 8, AdamW lr 1.5e-3 poly,
#      BAS over the selected pixels, the reference's head init, PreciseBN) with the shipped
#      default's split (split seed 0), the wc scene's smokeless frames as negatives, all 221
#      validation images, fp32, and a long schedule (STUDENT_EPOCHS, poly over all of them);
#   4. its hours curve (validation mIoU against cumulative training hours);
#   5. only with STAGE=ship, apart from the run (which may still be training): a checkpoint of it
#      calibrated and measured as the card reports it, copied into models/ with COPY=1.
#
# Resumable at each stage (the student's state is saved every 10 minutes within an epoch, `train
# --checkpoint-minutes`): run it again. Run folder: $RUNS (default
# $HOME/smoke_seg_runs/issue28_pidnet), outside the work tree; in the background:
# `nohup nice -n 19 bash scripts/pidnet_student.sh &`.
source "$(dirname "${BASH_SOURCE[0]}")/ablation_common.sh"
RUNS=${RUNS:-$HOME/smoke_seg_runs/issue28_pidnet}
TEACHER_RUN=${TEACHER_RUN:-$HOME/smoke_seg_runs/issue28_outside/outside_1.0_seed1}
STUDENT_EPOCHS=${STUDENT_EPOCHS:-26}
STAGE=${STAGE:-train}
mkdir -p "$RUNS"
student=$RUNS/student_s
source scripts/calibrate.sh

if [[ $STAGE == train ]]; then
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

  "$BIN" train --variant s --images "$AFM/images" --masks "$masks" --views "$AFM/views.csv" \
    --epochs "$STUDENT_EPOCHS" --batch-size 8 --lr 1.5e-3 --crop full --bas-norm selected \
    --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 \
    --human-masks "$DATA/masks" --max-val 221 --precise-bn 4 --head-init reference --precision fp32 \
    --threads 2 --seed 0 --split-seed 0 --out "$student" --resume > "$student.log" 2>&1
  "$BIN" hours-curve --run "PIDNet-S=$student" --column val_miou_human --out "$RUNS/hours_curve.png"
fi

# 5. Ship (STAGE=ship): the checkpoint CKPT (default: the run's best epoch by the trainer's
#    validation, best.safetensors) copied into $RUNS/ship with the run's split and metrics (the run
#    may go on), its threshold chosen by validation mIoU on the validation views' human masks
#    (scripts/calibrate.sh: the card's evaluation and gallery), then the card's other figures: the
#    false-positive rate on the rm scene's smokeless frames (never trained on: the wc scene's were
#    the negatives), the FIgLib frames with human masks (scenes never trained on), and an int8
#    build made as the default's is (7-bit weights, 24 wc frames, min/max) with the last 8
#    convolutions in fp32 (the head, whose ranges one uint8 scale cannot hold: docs/ablations.md,
#    "PIDNet-S in int8") beside fp32. COPY=1
#    copies the fp32 build and the metrics into models/ (the int8 build too when it is within
#    0.01 validation mIoU of fp32).
if [[ $STAGE == ship ]]; then
  S=$RUNS/ship
  mkdir -p "$S"
  cp "${CKPT:-$student/best.safetensors}" "$S/best.safetensors"
  cp "$student/split.json" "$student/metrics.csv" "$student/timing.csv" "$S/"
  "$BIN" export --checkpoint "$S/best.safetensors" --out "$S/model.onnx"
  calibrate "$S" 0.5 0.4 0.3 0.2 0.15 0.1
  eval_rm_smokeless "$S/model_calibrated.onnx" "$S/eval_rm_smokeless.json" > /dev/null
  figlib_index "$S/index_figlib.csv"
  eval_figlib "$S/model_calibrated.onnx" "$S/eval_figlib.json" "$S/index_figlib.csv" > /dev/null
  "$BIN" quantize --model "$S/model_calibrated.onnx" --out "$S/model_int8.onnx" \
    --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24 --reduce-range --fp32-tail 8
  eval_validation "$S/model_int8.onnx" "$S/split.json" "$S/eval_int8.json" --compare-to "$S/model_calibrated.onnx" > /dev/null
  python3 - "$S" <<'PY' | tee "$S/summary.txt"
import json, sys
s = sys.argv[1]
j = lambda n: json.load(open(f"{s}/{n}"))
e, rm, fl, q = j("eval.json"), j("eval_rm_smokeless.json"), j("eval_figlib.json"), j("eval_int8.json")
print(f"threshold {e['threshold']}: validation mIoU {e['miou']:.4f} (P {e['precision']:.3f} R {e['recall']:.3f} F1 {e['f1']:.3f}) on {e['n_images']} images")
print(f"rm smokeless false-positive rate {rm['fp_rate']:.3f} ({len(rm['fp_images'])} of {rm['n_smokeless']})")
print(f"FIgLib with human masks: mIoU {fl['miou']:.4f} on {fl['n_images']} images")
print(f"int8 (7-bit, 24 wc frames, last 8 convolutions fp32): validation mIoU {q['miou']:.4f}, agreement with fp32 {(q.get('agreement') or {}).get('mean_iou')}")
PY
  if [[ ${COPY:-0} == 1 ]]; then
    cp "$S/model_calibrated.onnx" models/pidnet_s_smoke.onnx
    cp "$S/metrics.csv" models/pidnet_s_smoke.metrics.csv
    python3 -c "import json,sys; sys.exit(0 if json.load(open(sys.argv[1]))['miou'] >= json.load(open(sys.argv[2]))['miou'] - 0.01 else 1)" \
      "$S/eval_int8.json" "$S/eval.json" && cp "$S/model_int8.onnx" models/pidnet_s_smoke.int8.onnx
  fi
fi
