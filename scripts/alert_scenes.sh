#!/usr/bin/env bash
# The alert's figures behind docs/alerts.md: every FIgLib scene of ../shared with a real ignition
# (the rm bag, the wc frames made into a bag), both embedded builds (int8, the node's default, and
# fp32), the node's defaults; then, from the recorded regions (no model), the sweep of
# alert_min_score with the novelty rule off and on, and the leave-one-scene-out choice of the
# rule's parameters, per build.
#
#   scripts/alert_scenes.sh [OUT]      # OUT: $HOME/smoke_seg_runs/alerts
#
# Resumable: a scene's timeline already in OUT is not run through the model again.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT="${1:-$HOME/smoke_seg_runs/alerts}"
SHARED="${SHARED:-../shared}"
BIN="${BIN:-target/debug/smoke_seg}"
[ -x "$BIN" ] || { echo "alert_scenes: $BIN is missing: cargo build --workspace first"; exit 1; }
RM_BAG="$SHARED/bags/figlib_rm_compressed"
WC_DIR="$SHARED/data/figlib/20190925_FIRE_wc-s-mobo-c"
[ -d "$RM_BAG" ] && [ -d "$WC_DIR" ] || { echo "alert_scenes: $RM_BAG or $WC_DIR is absent (the shared FIgLib data)"; exit 1; }
RM_IGNITION=1532815326
WC_IGNITION=1569442402
mkdir -p "$OUT"
[ -d "$OUT/wc_bag" ] || "$BIN" bag from-images "$WC_DIR" --out "$OUT/wc_bag" --compressed --stamps-from-names

for p in int8 fp32; do
  if [ ! -f "$OUT/rm_$p.json" ] || [ ! -f "$OUT/wc_$p.json" ]; then
    echo "== $p: the model over both scenes, the node's defaults"
    "$BIN" alert-eval "$RM_BAG" "$OUT/wc_bag" --ignition "$RM_IGNITION,$WC_IGNITION" --precision "$p" \
      --timelines "$OUT/tl_$p" --json "$OUT/defaults_$p.json"
    cp "$OUT/tl_$p/figlib_rm_compressed.json" "$OUT/rm_$p.json"
    cp "$OUT/tl_$p/wc_bag.json" "$OUT/wc_$p.json"
  fi
done

echo "== the sweep of alert_min_score, the novelty rule off and on (recorded regions)"
"$BIN" alert-eval "$OUT/rm_int8.json" "$OUT/rm_fp32.json" "$OUT/wc_int8.json" "$OUT/wc_fp32.json" \
  --ignition "$RM_IGNITION,$RM_IGNITION,$WC_IGNITION,$WC_IGNITION" \
  --sweep-min-score 0,0.5,0.6,0.7,0.75,0.8,0.85,0.9,0.95 \
  --json "$OUT/sweep.json" --curve "$OUT/sweep.png"

for p in int8 fp32; do
  echo "== leave one scene out, $p"
  "$BIN" alert-eval "$OUT/rm_$p.json" "$OUT/wc_$p.json" --ignition "$RM_IGNITION,$WC_IGNITION" \
    --leave-one-out --grid-min-score 0.75,0.8,0.85,0.9 --grid-min-novelty 0.3,0.5,0.7 \
    --grid-habit 0.3,0.5,0.7 --grid-min-growth 0,1,2 --json "$OUT/loo_$p.json"
done
echo "alert_scenes: figures in $OUT (defaults_<build>.json, sweep.json/png, loo_<build>.json)"
