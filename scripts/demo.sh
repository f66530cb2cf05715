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
bag=../shared/bags/figlib_rm_compressed
[ -d "$bag" ] || { echo "demo: $bag is absent; see README, Data, for where to get the FIgLib frames (then: smoke_seg bag from-images)"; exit 1; }
# The default model (models/lite0_fpn_smoke.int8.onnx, the int8 build of models/lite0_fpn_smoke.onnx)
# is embedded in the binary.
cargo build --release -p smoke_seg_node
rm -rf out/demo && mkdir -p out/demo
./target/release/smoke_seg replay "$bag" --out out/demo/bag \
  --timeline out/demo/timeline.json --frames out/demo/frames --overlay \
  --contact-sheet out/demo/contact_sheet.png --ignition-stamp 1532815326
# What an operator would have seen: the alert's figures from the timeline (no second model run)
./target/release/smoke_seg alert-eval out/demo/timeline.json --ignition 1532815326
echo "demo: results in $PWD/out/demo (bag/, timeline.json, frames/); open $PWD/out/demo/contact_sheet.png"
