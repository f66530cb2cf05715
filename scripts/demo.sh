#!/usr/bin/env bash
# The README's main job: replay the recorded FIgLib bag (../shared/bags/figlib_rm_compressed,
# 81 frames of a real ignition, 1920x1080 JPEG) through the detector with the embedded default model,
# print the summary, and write the results to out/demo/:
#   out/demo/bag/            the output rosbag2 bag (inputs + mask, detections, alert, overlay)
#   out/demo/timeline.json   one record per frame (stamp, detections, alert state)
#   out/demo/frames/         overlay PNGs of the frames with detections
#   out/demo/contact_sheet.png  overlays of the first frames with detections, then the frames
#                            from 3 minutes before to 12 minutes after ignition
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# Without ../shared's recorded bag, the same bag is built from FIgLib's rm scene (its frames'
# 1920x1080 centre, stamps from the file names): SMOKE_SEG_FIGLIB_RM names the downloaded folder
# (README, Data); SMOKE_SEG_DEMO_BAG another recorded bag.
bag=${SMOKE_SEG_DEMO_BAG:-../shared/bags/figlib_rm_compressed}
frames=${SMOKE_SEG_FIGLIB_RM:-../shared/data/figlib/20180728_FIRE_rm-w-mobo-c}
if [ ! -d "$bag" ]; then
  [ -d "$frames" ] || { echo "demo: neither the recorded bag $bag nor the rm scene's frames ($frames) are there: README, Data, says where to get FIgLib's 20180728_FIRE_rm-w-mobo-c; then SMOKE_SEG_FIGLIB_RM=<its folder> make demo"; exit 1; }
  build_bag=1
fi
# The default model (models/lite0_fpn_smoke.onnx, fp32; its int8 build is models/lite0_fpn_smoke.int8.onnx)
# is embedded in the binary.
# Only what the demo needs (not libtorch, the peers' Python or colcon: those are make test's):
# the build's tools first, then ONNX Runtime downloads while cargo compiles.
bash scripts/setup.sh tools
mkdir -p .cache
bash scripts/setup.sh ort > .cache/setup-ort.log 2>&1 &
ort_pid=$!
t0=$(date +%s)
cargo build --release -p smoke_seg_node
t1=$(date +%s)
wait "$ort_pid" || { cat .cache/setup-ort.log; echo "demo: installing ONNX Runtime failed (log above)"; exit 1; }
rm -rf out/demo && mkdir -p out/demo
if [ -n "${build_bag:-}" ]; then
  bag=out/demo/input
  echo "demo: building the bag from $frames (smoke_seg bag from-images)"
  ./target/release/smoke_seg bag from-images "$frames" --out "$bag" --compressed --stamps-from-names --crop 1920x1080
fi
./target/release/smoke_seg replay "$bag" --out out/demo/bag \
  --timeline out/demo/timeline.json --frames out/demo/frames --overlay \
  --contact-sheet out/demo/contact_sheet.png --ignition-stamp 1532815326
t2=$(date +%s)
# What an operator would have seen: the alert's figures from the timeline (no second model run)
./target/release/smoke_seg alert-eval out/demo/timeline.json --ignition 1532815326
echo "demo: results in $PWD/out/demo (bag/, timeline.json, frames/); open $PWD/out/demo/contact_sheet.png"
echo "demo: release build $((t1 - t0)) s (ONNX Runtime fetched beside it), replay $((t2 - t1)) s"
