# Sourced by scripts/train_default_model.sh and scripts/pidnet_student.sh (their BIN, AFM, DATA and
# RUNS set): the threshold calibration both shipped networks went through, and the evaluations
# their cards report.
#
# calibrate RUN THRESHOLDS...: evaluates RUN/model.onnx on the validation views' human masks at
# each threshold, exports RUN/best.safetensors with the best one to RUN/model_calibrated.onnx and
# writes the card's evaluation (RUN/eval.json, RUN/eval_gallery.png).
calibrate() {
  local run="$1" t m best_t=0.5 best_m=-1; shift
  for t in "$@"; do
    $BIN eval --model "$run/model.onnx" --images "$AFM/images" --masks "$DATA/masks/masks" \
      --index "$DATA/masks/index.csv" --split "$run/split.json" --views "$AFM/views.csv" \
      --size 480x640 --threshold "$t" --json "$run/threshold_$t.json" > /dev/null
    m=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['miou'])" "$run/threshold_$t.json")
    echo "threshold $t: validation mIoU $m"
    if python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) > float(sys.argv[2]) else 1)" "$m" "$best_m"; then best_t=$t; best_m=$m; fi
  done
  echo "chosen threshold $best_t (validation mIoU $best_m)"
  $BIN export --checkpoint "$run/best.safetensors" --threshold "$best_t" --out "$run/model_calibrated.onnx"
  eval_validation "$run/model_calibrated.onnx" "$run/split.json" "$run/eval.json" --gallery "$run/eval_gallery.png"
}

# eval_validation MODEL SPLIT JSON [FLAGS...]: MODEL on the validation views of SPLIT with their
# human masks (the AFM images and the masks set's own), 480x640, into JSON; FLAGS are eval's
# (--compare-to FP32 for an int8 build's agreement, --gallery PNG, ...).
eval_validation() {
  local model="$1" split="$2" json="$3"; shift 3
  $BIN eval --model "$model" "$@" --images "$AFM/images" --images "$DATA/masks/images" \
    --masks "$DATA/masks/masks" --index "$DATA/masks/index.csv" --split "$split" --views "$AFM/views.csv" \
    --size 480x640 --json "$json"
}

# eval_rm_smokeless MODEL JSON: MODEL's false-positive rate on the rm scene's smokeless frames
# (40, never trained on; 1920x1280, so 576x864 keeps their aspect), into JSON.
eval_rm_smokeless() {
  mkdir -p "$RUNS/no_masks"
  $BIN eval --model "$1" --images "$DATA/figlib" --masks "$RUNS/no_masks" \
    --smokeless-figlib "$DATA/figlib/20180728_FIRE_rm-w-mobo-c" --size 576x864 --json "$2"
}

# figlib_index FILE: the masks set's index cut to its FIgLib frames (12, scenes never trained on).
figlib_index() {
  { head -n 1 "$DATA/masks/index.csv"; grep ',figlib,' "$DATA/masks/index.csv"; } > "$1"
}

# eval_figlib MODEL JSON INDEX [FLAGS...]: MODEL on the frames of INDEX (figlib_index's) with their
# human masks, 480x640, into JSON.
eval_figlib() {
  local model="$1" json="$2" index="$3"; shift 3
  $BIN eval --model "$model" "$@" --images "$DATA/masks/images" --masks "$DATA/masks/masks" \
    --index "$index" --size 480x640 --json "$json"
}
