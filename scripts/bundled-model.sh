#!/usr/bin/env bash
# The bundled default model: edge, joint, trained on synthetic street scenes, then
# exported as f16 and int8 (calibrated on training frames) into models/ (and f32 into OUT), and
# measured by scripts/results.sh (docs/results.md). Resumable: rerun it after an interruption and the
# training continues from its last checkpoint.
# Env: DEVICE (any s3m-train --device, default flex: scripts/trainer-device.sh), OUT (default out/bundle), STEPS (default 3000), PRETRAIN_STEPS (stage 1's, see
# scripts/matching-pretrain.sh), THREADS (default 2: burn-flex uses both cores; about 3 s per
# step at 128x320 on this 2-core machine: 2 h 30 min). lr 2e-4 (RAFT-Stereo's): the rate at
# which edge learned scripts/matching-check.sh's pure-matching task.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/bundle}
STEPS=${STEPS:-3000}
THREADS=${THREADS:-2}
SIZE=640x192
bin=target/release
. scripts/trainer-device.sh
cargo build -q --release -p s3m -p s3m-trainer "${TRAINER_FEATURES[@]}"
[ -d "$OUT/train/training" ] || $bin/s3m synth --out "$OUT/train" --frames 1000 --seed 1 --size $SIZE --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size $SIZE --variation all
# Stage 1: matching (scripts/matching-pretrain.sh says why).
THREADS=$THREADS bash scripts/matching-pretrain.sh "$OUT"
pre="$OUT/pretrain"
# Stage 2: street scenes, from the stage-1 weights.
run="$OUT/run"
if [ -f "$run/latest" ]; then
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --resume "$run"
else
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --preset edge --data "$OUT/train/training" --format kitti2015 \
    --steps "$STEPS" --crop 128x320 --lr 2e-4 --task joint --alpha 0.1 --out "$run" --init "$pre" \
    --val-fraction 0.04 --val-every 500 --val-frames 10 --checkpoint-every 100
fi
mkdir -p models
$bin/s3m-train export --checkpoint "$run" --precision f32 --out "$OUT/edge-synthetic-f32.safetensors"
$bin/s3m-train export --checkpoint "$run" --precision f16 --out models/edge-synthetic-f16.safetensors
$bin/s3m-train export --checkpoint "$run" --precision int8 --calib "$OUT/train/training" --calib-frames 32 \
  --out models/edge-synthetic-int8.safetensors
OUT=$OUT bash scripts/results.sh
