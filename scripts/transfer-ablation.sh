#!/usr/bin/env bash
# What each ingredient of scripts/things-street-model.sh buys on real cameras (issue 18): the
# same `edge` joint network trained four ways on the same budget of steps, short runs, each from
# the same weights: SHIFT_STEPS steps on scripts/shift-set.py's pure-matching pairs (stage 0 of
# the recipe; from random weights, things scenes alone teach no matching at this budget):
#   street            street scenes only (STEPS steps)
#   street-fx         the same scenes through the camera effects
#   things-street     things (STEPS/2), then street scenes (STEPS/2) from those weights
#   things-street-fx  both through the camera effects (the recipe's ingredients)
# Each run is exported as f32 and scored by scripts/real-frames.sh on the four shared real frames
# (per frame and their mean, next to SGBM), and by `s3m eval` on held-out street scenes at
# 1242x375 and 640x192. Scenes at 1242x375, 500 frames a set; one variant at a time on both
# cores. Resumable: rerun it and finished parts are skipped, a run continues from its last
# checkpoint. Env: STEPS (1200), SHIFT_STEPS (300), CROP (128x320), DEVICE (tch-cpu), OUT (out/transfer-ablation),
# THREADS (2), CARGO_TARGET_DIR (target). OUT/report.md collects the tables.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/transfer-ablation}
STEPS=${STEPS:-1200}
SHIFT_STEPS=${SHIFT_STEPS:-300}
CROP=${CROP:-128x320}
THREADS=${THREADS:-2}
DEVICE=${DEVICE:-tch-cpu}
SIZE=1242x375
bin=${CARGO_TARGET_DIR:-target}/release
. scripts/trainer-device.sh
cargo build -q --release -p s3m -p s3m-trainer "${TRAINER_FEATURES[@]}"
. scripts/recipe-lib.sh
[ -f "$OUT/data/shift/.complete" ] || { python3 scripts/shift-set.py "$OUT/data/shift" --frames 1000 \
  --size 256x96 --max-disparity 47 --seed 2 && touch "$OUT/data/shift/.complete"; }
CROP=64x192 train "$OUT/runs/shift" "$SHIFT_STEPS" "$OUT/data/shift" --val-every 0
for fx in "" -fx; do
  effects=${fx:+--camera-effects}
  synth "$OUT/data/things$fx" --kind things --frames 500 --seed 1 --size $SIZE $effects
  synth "$OUT/data/street$fx" --frames 500 --seed 1 --size $SIZE --variation all $effects
done
synth "$OUT/data/test-1242" --frames 40 --seed 1000 --size $SIZE --variation all
synth "$OUT/data/test-640" --frames 40 --seed 1000 --size 640x192 --variation all
report="$OUT/report.md"
echo "# Transfer ablation: $SHIFT_STEPS shift-set steps, then $STEPS steps each, $CROP crops, $DEVICE" >"$report"
# The baseline and the recipe's ingredients first, so that a cut run has the main comparison.
for v in street things-street-fx street-fx things-street; do
  fx=${v#*street}
  runs="$OUT/runs/$v"
  mkdir -p "$runs"
  if [[ $v == things-* ]]; then
    train "$runs/things" $((STEPS / 2)) "$OUT/data/things$fx" --init "$OUT/runs/shift" --val-every 0
    train "$runs/street" $((STEPS - STEPS / 2)) "$OUT/data/street$fx" --init "$runs/things" --val-every 0
  else
    train "$runs/street" "$STEPS" "$OUT/data/street$fx" --init "$OUT/runs/shift" --val-every 0
  fi
  model="$runs/edge-f32.safetensors"
  [ -f "$model" ] || $bin/s3m-train export --checkpoint "$runs/street" --precision f32 --out "$model"
  [ -f "$runs/real/real-frames.md" ] || bash scripts/real-frames.sh "$model" "$runs/real" >/dev/null
  { echo; echo "## $v"; echo; cat "$runs/real/real-frames.md"; } >>"$report"
  for t in test-1242 test-640; do
    [ -f "$runs/$t.txt" ] || $bin/s3m eval --model "$model" --data "$OUT/data/$t/training" --jobs 2 >"$runs/$t.txt"
    echo "$t: $(grep -E '^  (EPE|PEP>3|mIoU) ' "$runs/$t.txt" | tr -s ' ' | tr '\n' ';')" >>"$report"
  done
done
cat "$report"
