#!/usr/bin/env bash
# Float vs int8 of a trained model: calibrates on frames it was trained on (never the
# test set), exports one int8 file per calibration choice, and runs `s3m parity` (per-layer
# divergence + end metrics on the held-out set) and `s3m bench --quant` for each.
# Env: OUT (default out/edge-ablation), FLOAT (default $OUT/models/edge-joint.safetensors),
# FRAMES (calibration frames, default 16), SIZE (bench size, default 640x192).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/edge-ablation}
FLOAT=${FLOAT:-$OUT/models/edge-joint.safetensors}
FRAMES=${FRAMES:-16}
SIZE=${SIZE:-640x192}
bin=target/release
cargo build -q --release -p s3m -p s3m-trainer
[ -f "$FLOAT" ] || { echo "no float model at $FLOAT (run scripts/edge-ablation.sh first)"; exit 1; }
[ -d "$OUT/calib/training" ] || $bin/s3m synth --out "$OUT/calib" --frames 32 --seed 1 --size 640x192 --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size 640x192 --variation all
mkdir -p "$OUT/int8"
for choice in "minmax max" "percentile:99.99 max" "minmax mse"; do
  set -- $choice
  name=$(echo "$1-$2" | tr ':' '_')
  q="$OUT/int8/$(basename "$FLOAT" .safetensors)-$name.safetensors"
  $bin/s3m-train export --float "$FLOAT" --precision int8 --calib "$OUT/calib" \
    --calib-frames "$FRAMES" --ranges "$1" --weights "$2" --out "$q"
  $bin/s3m parity --float "$FLOAT" --quant "$q" --data "$OUT/test/training" --layer-frames 2 \
    --jobs 2 | tee "$OUT/int8/parity-$name.txt"
done
$bin/s3m bench --model "$FLOAT" --quant "$q" --size "$SIZE" --runs 3 | tee "$OUT/int8/bench.txt"
