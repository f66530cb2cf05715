#!/usr/bin/env bash
# Trains the models this project ships, every step recorded. Every stage resumes: run the script
# again after an interruption.
#
# The shipped default (models/lite0_fpn_smoke.onnx, MODEL=lite0, the default): EfficientNet-Lite0
# from its ImageNet weights (`make setup` converts them) with an FPN decoder, trained on the
# training views' boxes alone (box supervision: projection + pairwise + background outside the
# boxes) with smokeless FIgLib frames of the wc scene as hard negatives, best epoch by the whole
# prediction's validation mIoU against the human masks of the validation views.
#
#   scripts/train_default_model.sh                  # lite0, then ship_lite0
#   STAGE=ship_lite0 scripts/train_default_model.sh
#   STAGE=int8_study scripts/train_default_model.sh # only: int8 calibrations compared (issue 28)
#
# The method's PIDNet path (MODEL=pidnet; the model shipped before, models/pidnet_s_smoke.onnx):
# the boxsup teacher (PIDNet-M, boxes only), its pseudo-masks for every image, then PIDNet-S
# distilled from them.
#
#   MODEL=pidnet scripts/train_default_model.sh            # all PIDNet stages
#   MODEL=pidnet STAGE=distil scripts/train_default_model.sh   # from one stage on (teacher|teach|distil|ship|reproduce)
#   MODEL=pidnet STAGE=reproduce scripts/train_default_model.sh  # only: rerun the student's first epoch, compare
#
# Data: ../shared (or SMOKE_SEG_DATA) with data/afm/{images,boxes,views.csv} and data/masks.
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${SMOKE_SEG_DATA:-../shared/data}
RUNS=${RUNS:-out/runs}
THREADS=${THREADS:-2}
TEACHER_EPOCHS=${TEACHER_EPOCHS:-6}
STUDENT_EPOCHS=${STUDENT_EPOCHS:-7}
MODEL=${MODEL:-lite0}
if [[ -z ${BIN:-} ]]; then
  BIN=target/release/smoke_seg_train
  cargo build --release -p smoke_seg_train
fi
mkdir -p "$RUNS"
AFM="$DATA/afm"
if [[ $MODEL == lite0 ]]; then
  STAGE=${STAGE:-lite0}
  stages=(lite0 ship_lite0 int8_study)
else
  STAGE=${STAGE:-teacher}
  stages=(teacher teach distil ship reproduce)
fi
start=0
for i in "${!stages[@]}"; do [[ ${stages[$i]} == "$STAGE" ]] && start=$i; done
run_stage() { local i; for i in "${!stages[@]}"; do [[ ${stages[$i]} == "$1" ]] && [[ $i -ge $start ]] && return 0; done; return 1; }

source scripts/calibrate.sh

# L1. EfficientNet-Lite0 + FPN, box supervision from ImageNet weights. Stem and stages to stride 4
#     frozen (their backward was half of a step's time), bf16 convolutions, 320x416 crops (75 %
#     around a box) of the 640x480 frames, the wc scene's smokeless frames as 15 % extra draws.
#     As run: the first epoch under a 12-epoch schedule (`--stop-after 1`), then resumed with
#     `--epochs 5` so the run fit the session (the poly schedule shortened from epoch 2 on).
lite0=(train --variant lite0 --pretrained .cache/pretrained/efficientnet-lite0.safetensors
  --boxes "$AFM/boxes" --images "$AFM/images" --views "$AFM/views.csv" --human-masks "$DATA/masks"
  --batch-size 8 --lr 1e-3 --crop 320x416 --anchored 0.75
  --negatives "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --negative-share 0.15 --outside-weight 1.0
  --best-by detector --freeze-to-stride 4 --precision bf16 --precise-bn 4 --max-val 221 --threads "$THREADS" --seed 0)
if run_stage lite0; then
  [[ -f "$RUNS/lite0_boxsup/metrics.csv" ]] || $BIN "${lite0[@]}" --out "$RUNS/lite0_boxsup" --epochs 12 --stop-after 1 --resume
  $BIN "${lite0[@]}" --out "$RUNS/lite0_boxsup" --epochs "${LITE0_EPOCHS:-5}" --resume
fi

# L2. Threshold by validation mIoU (human masks of the validation views), the card's evaluation,
#     false positives on the rm scene's smokeless frames (never trained on), the copy in models/.
if run_stage ship_lite0; then
  L="$RUNS/lite0_boxsup"
  calibrate "$L" 0.7 0.6 0.5 0.4 0.3 0.2
  eval_rm_smokeless "$L/model_calibrated.onnx" "$L/eval_rm_smokeless.json"
  # L3. The int8 build (the node's default): static QDQ with 7-bit weights (--reduce-range: x86
  #     CPUs without VNNI saturate with full-range ones), activation ranges from 24 frames of the
  #     wc scene (trained on as negatives, never scored), then the same evaluation, with the
  #     agreement of its masks with the fp32 model's on the validation frames. (The shipped build
#     of 18 December 2026 was made from models/lite0_fpn_smoke.onnx by the int8_study stage's
#     `quantize ... --reduce-range` on the same 24 frames: the checkpoint is not in the repository.)
  $BIN export --checkpoint "$L/best.safetensors" --threshold "$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['threshold'])" "$L/eval.json")" \
    --precision int8 --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24 --reduce-range \
    --out "$L/model_int8.onnx"
  eval_validation "$L/model_int8.onnx" "$L/split.json" "$L/eval_int8.json" --compare-to "$L/model_calibrated.onnx"
  eval_rm_smokeless "$L/model_int8.onnx" "$L/eval_rm_smokeless_int8.json"
  mkdir -p models
  cp "$L/model_calibrated.onnx" models/lite0_fpn_smoke.onnx
  cp "$L/model_int8.onnx" models/lite0_fpn_smoke.int8.onnx
  cp "$L/metrics.csv" models/lite0_fpn_smoke.metrics.csv
fi

# L4. Which calibration keeps the int8 build's quality off the calibration scene: the shipped
#     fp32 model (models/lite0_fpn_smoke.onnx) quantized on (a) 24 smokeless frames of the wc
#     scene (the shipped int8 build's recipe), (b) 48 frames across the training views (40 AFM
#     smoke images, round-robin over the views of split.json's training images, and 8 smokeless
#     wc frames), min/max, (c) the same frames, each image's central 99.99 %; each scored on the
#     validation views beside the fp32 model (and the FIgLib frames with human masks, apart) and
#     its masks compared with the fp32 model's; (d), (e): (a) and (b) with 7-bit weights; (f)-(h):
#     7-bit weights with (c)'s percentile and with the entropy rule on (a) and (b)'s frames; each
#     build's false-positive rate on the rm scene's smokeless frames. Only with MODEL=lite0
#     STAGE=int8_study (not part of a plain run).
if [[ $STAGE == int8_study ]]; then
  S="$RUNS/int8_study"; C="$S/calibration_training_views"
  SPLIT=${SPLIT:-$RUNS/lite0_boxsup/split.json}
  [[ -d $C ]] || { mkdir -p "$C" && python3 - "$SPLIT" "$AFM/views.csv" "$AFM/images" "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" "$C" <<'PY'
import csv, json, os, sys
split, views_csv, images, wc, out = sys.argv[1:]
train = set(json.load(open(split))["train_images"])
by_view = {}
for row in csv.DictReader(open(views_csv)):
    if row["image"] in train:
        by_view.setdefault(row["view"], []).append(row["image"])
queues = [sorted(v) for _, v in sorted(by_view.items())]
picked = []
while len(picked) < 40 and any(queues):
    for q in queues:
        if q and len(picked) < 40:
            picked.append(q.pop(len(q) // 2))
for name in picked:
    os.symlink(os.path.abspath(os.path.join(images, name + ".jpg")), os.path.join(out, "afm_" + name + ".jpg"))
smokeless = sorted(f for f in os.listdir(wc) if "_-" in f)
for f in smokeless[:: max(1, len(smokeless) // 8)][:8]:
    os.symlink(os.path.abspath(os.path.join(wc, f)), os.path.join(out, "wc_" + f))
print(f"calibration set: {len(picked)} AFM training-view images from {len(queues)} views, {min(8, len(smokeless))} smokeless wc frames")
PY
  }
  # (each step is skipped when its output is there: run the stage again after an interruption)
  [[ -f $S/int8_wc24.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx --out "$S/int8_wc24.onnx" \
    --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24
  [[ -f $S/int8_views48.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx --out "$S/int8_views48.onnx" \
    --calibration "$C" --calibration-images 48
  [[ -f $S/int8_views48_p9999.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx \
    --out "$S/int8_views48_p9999.onnx" --calibration "$C" --calibration-images 48 --calibration-percentile 99.99
  # (d), (e): (a) and (b) with 7-bit weights (--reduce-range), for x86 CPUs without AVX-512 VNNI
  [[ -f $S/int8_wc24_r7.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx --out "$S/int8_wc24_r7.onnx" \
    --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24 --reduce-range
  [[ -f $S/int8_views48_r7.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx \
    --out "$S/int8_views48_r7.onnx" --calibration "$C" --calibration-images 48 --reduce-range
  # (f)-(h), 20 December 2026: 7-bit weights with clipped ranges, the central 99.99 % of the
  # training-view frames, and the entropy (KL) rule on them and on the wc frames.
  [[ -f $S/int8_views48_r7_p9999.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx \
    --out "$S/int8_views48_r7_p9999.onnx" --calibration "$C" --calibration-images 48 --reduce-range --calibration-percentile 99.99
  [[ -f $S/int8_views48_r7_kl.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx \
    --out "$S/int8_views48_r7_kl.onnx" --calibration "$C" --calibration-images 48 --reduce-range --calibration-entropy
  [[ -f $S/int8_wc24_r7_kl.onnx ]] || $BIN quantize --model models/lite0_fpn_smoke.onnx --out "$S/int8_wc24_r7_kl.onnx" \
    --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24 --reduce-range --calibration-entropy
  builds=(fp32:models/lite0_fpn_smoke.onnx shipped_int8:models/lite0_fpn_smoke.int8.onnx wc24:$S/int8_wc24.onnx
    views48:$S/int8_views48.onnx views48_p9999:$S/int8_views48_p9999.onnx wc24_r7:$S/int8_wc24_r7.onnx
    views48_r7:$S/int8_views48_r7.onnx views48_r7_p9999:$S/int8_views48_r7_p9999.onnx
    views48_r7_kl:$S/int8_views48_r7_kl.onnx wc24_r7_kl:$S/int8_wc24_r7_kl.onnx)
  for m in "${builds[@]}"; do
    compare=(); [[ ${m%%:*} == fp32 ]] || compare=(--compare-to models/lite0_fpn_smoke.onnx)
    [[ -f $S/eval_${m%%:*}.json ]] || eval_validation "${m#*:}" "$SPLIT" "$S/eval_${m%%:*}.json" "${compare[@]}" > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); a=r.get('agreement') or {}; print(sys.argv[2], 'mIoU', round(r['miou'],4), {k: round(v['miou'],4) for k,v in r['per_source'].items()}, 'agreement', a.get('mean_iou'))" "$S/eval_${m%%:*}.json" "${m%%:*}"
  done
  # The FIgLib frames with human masks (12, scenes never trained on), apart.
  figlib_index "$S/index_figlib.csv"
  for m in "${builds[@]}"; do
    compare=(); [[ ${m%%:*} == fp32 ]] || compare=(--compare-to models/lite0_fpn_smoke.onnx)
    [[ -f $S/eval_figlib_${m%%:*}.json ]] || eval_figlib "${m#*:}" "$S/eval_figlib_${m%%:*}.json" "$S/index_figlib.csv" "${compare[@]}" > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); a=r.get('agreement') or {}; print(sys.argv[2], 'FIgLib mIoU', round(r['miou'],4), r['n_images'], 'images, agreement', a.get('mean_iou'))" "$S/eval_figlib_${m%%:*}.json" "${m%%:*}"
  done
  # The rm scene's smokeless frames (40, never trained on): the false-positive rate of each build.
  for m in "${builds[@]}"; do
    [[ -f $S/eval_rm_${m%%:*}.json ]] || eval_rm_smokeless "${m#*:}" "$S/eval_rm_${m%%:*}.json" > /dev/null
    python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(sys.argv[2], 'rm smokeless false-positive rate', r['fp_rate'], 'of', r['n_smokeless'])" "$S/eval_rm_${m%%:*}.json" "${m%%:*}"
  done
fi

# 1. The boxsup teacher: PIDNet-M trained on boxes alone (projection + pairwise losses), 192x192
#    crops at full resolution (75 % around a box), validation views held out (seed 0, 20 %).
#    Both shipped networks were trained with the reference's head initialisation (`--head-init
#    reference`; the default `prior` came later), which these commands keep (the student's first
#    epoch is checked by the reproduce stage; the teacher's rerun was not checked).
if run_stage teacher; then
  $BIN train --variant m --images "$AFM/images" --boxes "$AFM/boxes" --views "$AFM/views.csv" \
    --out "$RUNS/boxsup_m" --epochs "$TEACHER_EPOCHS" --batch-size 16 --lr 1e-3 --lr-schedule constant --crop 192x192 \
    --human-masks "$DATA/masks" --max-val 100 --precise-bn 4 --head-init reference --precision fp32 --threads "$THREADS" --seed 0 --resume
fi

# 2. Its pseudo-masks for every image (network mask inside each box, see the teachers docs).
if run_stage teach; then
  $BIN teach --teacher boxsup --checkpoint "$RUNS/boxsup_m/best.safetensors" \
    --boxes "$AFM/boxes" --images "$AFM/images" --out "$RUNS/boxsup_masks"
  $BIN teacher-report --masks-dir "$RUNS/boxsup_masks" --human "$DATA/masks" --split "$RUNS/boxsup_m/split.json" --views "$AFM/views.csv" \
    --json "$RUNS/boxsup_masks_report.json" --gallery "$RUNS/boxsup_masks_gallery.png"
fi

# 3. PIDNet-S distilled from the teacher's masks (the method's four-term loss) on whole frames
#    (crops around the smoke trained a student that found nothing on whole frames: its pyramid
#    pooling sees another context), best epoch by validation mIoU against the human masks of the
#    validation views. BAS as a mean over the selected pixels: with `--bas-norm all` (the
#    method's code, the default) the same run had validation mIoU 0.004 after 6 epochs against
#    0.095 (both at threshold 0.5).
student=(train --variant s --images "$AFM/images" --masks "$RUNS/boxsup_masks" --views "$AFM/views.csv"
  --epochs "$STUDENT_EPOCHS" --batch-size 8 --lr 1.5e-3 --crop full --bas-norm selected
  --human-masks "$DATA/masks" --max-val 100 --precise-bn 4 --head-init reference --precision fp32 --threads "$THREADS" --seed 0)
if run_stage distil; then
  $BIN "${student[@]}" --out "$RUNS/student_s" --resume
fi

# 4. The threshold: the one with the best validation mIoU (human masks of the validation views),
#    written into the model's metadata; then the evaluation the model card reports, and the copy
#    under models/.
if run_stage ship; then
  calibrate "$RUNS/student_s" 0.5 0.4 0.3 0.2 0.15 0.1 0.05
  # False positives on the smokeless FIgLib frames (1920x1280, so 576x864 keeps their aspect).
  mkdir -p "$RUNS/no_masks"
  $BIN eval --model "$RUNS/student_s/model_calibrated.onnx" --images "$DATA/figlib" --masks "$RUNS/no_masks" \
    --smokeless-figlib "$DATA/figlib/20180728_FIRE_rm-w-mobo-c" --smokeless-figlib "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" \
    --size 576x864 --json "$RUNS/student_s/eval_figlib_smokeless.json"
  mkdir -p models
  cp "$RUNS/student_s/model_calibrated.onnx" models/pidnet_s_smoke.onnx
fi

# 4b. int8 builds of it, quantized as the default's is (L3: 7-bit weights, 24 wc frames,
#     min/max) with the last N convolutions kept in fp32 (`--fp32-tail N`, N = 0 4 8 12 20), each
#     evaluated beside the fp32 model. Not copied into models/: made so from
#     models/pidnet_s_smoke.onnx on 21 December 2026 (the checkpoint is not in the repository;
#     that file is this step's model_calibrated.onnx) they scored validation mIoU 0.001, 0.068,
#     0.159, 0.164, 0.150 against fp32's 0.187 (masks agreeing 0.005, 0.57, 0.81, 0.82, 0.79):
#     the head's activations span hundreds on haze and smoke, beyond one uint8 scale; with it in
#     fp32 the rest still loses 0.03 (docs/ablations.md, "PIDNet-S in int8"), so the node runs
#     PIDNet-S in fp32 (its card).
if run_stage ship; then
  Q="$RUNS/pidnet_s_int8"; mkdir -p "$Q"
  for tail in 0 4 8 12 20; do
    $BIN quantize --model "$RUNS/student_s/model_calibrated.onnx" --out "$Q/model_int8_tail$tail.onnx" \
      --calibration "$DATA/figlib/20190925_FIRE_wc-s-mobo-c" --calibration-images 24 --reduce-range --fp32-tail "$tail"
    eval_validation "$Q/model_int8_tail$tail.onnx" "$RUNS/student_s/split.json" "$Q/eval_int8_tail$tail.json" \
      --compare-to "$RUNS/student_s/model_calibrated.onnx"
  done
fi

# 5. Reproducibility: the student's first epoch again (same seed, same schedule) into another
#    folder; its metrics.csv row must equal the recorded one (to 1e-6).
if run_stage reproduce; then
  rm -rf "$RUNS/student_s_epoch1"
  $BIN "${student[@]}" --out "$RUNS/student_s_epoch1" --stop-after 1 --no-export
  python3 - "$RUNS/student_s/metrics.csv" "$RUNS/student_s_epoch1/metrics.csv" <<'PY'
import csv, math, sys
rows = [next(csv.DictReader(open(p))) for p in sys.argv[1:]]
bad = [k for k in rows[0] if rows[0][k] != rows[1][k] and not (rows[0][k] and rows[1][k] and math.isclose(float(rows[0][k]), float(rows[1][k]), abs_tol=1e-6))]
if bad:
    sys.exit("first epoch NOT reproduced: " + ", ".join(f"{k} {rows[0][k]} vs {rows[1][k]}" for k in bad))
print("first epoch reproduced: every metrics.csv value of epoch 1 within 1e-6")
PY
fi
