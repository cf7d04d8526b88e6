#!/usr/bin/env bash
# The bundled default model (issue 7): edge, joint, trained on synthetic street scenes, then
# exported as f16 and int8 (calibrated on training frames) into models/, and evaluated on
# held-out scenes next to OpenCV SGBM. Resumable: rerun it after an interruption and the
# training continues from its last checkpoint.
# Env: OUT (default out/bundle), STEPS (default 3000), THREADS (default 1).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/bundle}
STEPS=${STEPS:-3000}
THREADS=${THREADS:-1}
SIZE=640x192
bin=target/release
cargo build -q --release -p s3m-tools -p s3m-trainer
[ -d "$OUT/train/training" ] || $bin/s3m synth --out "$OUT/train" --frames 1000 --seed 1 --size $SIZE --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size $SIZE --variation all
run="$OUT/run"
if [ -f "$run/latest" ]; then
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train --resume "$run"
else
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train --preset edge --data "$OUT/train/training" --format kitti2015 \
    --steps "$STEPS" --crop 160x320 --lr 1e-3 --task joint --alpha 0.1 --out "$run" \
    --val-fraction 0.04 --val-every 250 --val-frames 10 --checkpoint-every 100
fi
mkdir -p models
$bin/s3m-train export --checkpoint "$run" --precision f16 --out models/edge-synthetic-f16.safetensors
$bin/s3m-train export --checkpoint "$run" --precision int8 --calib "$OUT/train" --calib-frames 32 \
  --out models/edge-synthetic-int8.safetensors
$bin/s3m eval --model models/edge-synthetic-int8.safetensors --data "$OUT/test/training" | tee "$OUT/eval-int8.txt"
python3 scripts/sgbm.py "$OUT/test/training" "$OUT/sgbm-test" >/dev/null
$bin/s3m score --pred "$OUT/sgbm-test" --gt "$OUT/test/training" | tee "$OUT/sgbm.txt"
