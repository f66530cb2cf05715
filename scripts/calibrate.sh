# Sourced by scripts/train_default_model.sh and scripts/pidnet_student.sh (their BIN, AFM and DATA
# set): the threshold calibration both shipped networks went through.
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
  $BIN eval --model "$run/model_calibrated.onnx" --images "$AFM/images" --images "$DATA/masks/images" \
    --masks "$DATA/masks/masks" --index "$DATA/masks/index.csv" --split "$run/split.json" --views "$AFM/views.csv" \
    --size 480x640 --json "$run/eval.json" --gallery "$run/eval_gallery.png"
}
