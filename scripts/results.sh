#!/usr/bin/env bash
# The measurements docs/results.md quotes, for the bundled model (scripts/bundled-model.sh):
# `s3m eval` of int8, f16 and f32 on the held-out synthetic scenes and on the shared real KITTI
# 2015 frame, `s3m parity` of f32 vs int8 (per layer, and end metrics), OpenCV SGBM on both (scripts/sgbm.py installs opencv-python-headless itself), and
# `s3m bench` of f32 vs int8. Every output goes to OUT/results/*.txt. Env: OUT (default
# out/bundle), RUNS (bench runs per size, default 3).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/bundle}
RUNS=${RUNS:-3}
bin=target/release
cargo build -q --release -p s3m
res="$OUT/results"
mkdir -p "$res"
test_set="$OUT/test/training"
[ -d "$test_set" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size 640x192 --variation all
real=../shared/data/kitti2015/training
int8=models/edge-synthetic-int8.safetensors f16=models/edge-synthetic-f16.safetensors
f32="$OUT/edge-synthetic-f32.safetensors"
for model in "$int8" "$f16" "$f32"; do
  name=$(basename "$model" .safetensors)
  # f32 on the synthetic scenes comes with the per-layer comparison below.
  [ "$model" = "$f32" ] || $bin/s3m eval --model "$model" --data "$test_set" --jobs 2 | tee "$res/$name.synthetic.txt"
  if [ -d "$real" ]; then $bin/s3m eval --model "$model" --data "$real" | tee "$res/$name.kitti2015.txt"; fi
done
$bin/s3m parity --float "$f32" --quant "$int8" --data "$test_set" --layer-frames 2 --jobs 2 | tee "$res/parity.synthetic.txt"
python3 scripts/sgbm.py "$test_set" "$OUT/sgbm-synthetic" >/dev/null
$bin/s3m score --pred "$OUT/sgbm-synthetic" --gt "$test_set" | tee "$res/sgbm.synthetic.txt"
if [ -d "$real" ]; then
  python3 scripts/sgbm.py "$real" "$OUT/sgbm-kitti2015" >/dev/null
  $bin/s3m score --pred "$OUT/sgbm-kitti2015" --gt "$real" | tee "$res/sgbm.kitti2015.txt"
else
  echo "SKIPPED: $real is absent: no real-frame rows" | tee "$res/kitti2015.skipped.txt"
fi
$bin/s3m infer --model "$int8" --left samples/street/left.png --right samples/street/right.png \
  --out "$OUT/infer" | tee "$res/infer.txt"
$bin/s3m bench --model "$f32" --quant "$int8" --runs "$RUNS" | tee "$res/bench.txt"
