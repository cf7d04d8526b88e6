#!/usr/bin/env bash
# The candidate for the next bundled model (issue 18): `edge`, joint, trained only on s3m's
# scenes, the way stereo networks that transfer to real cameras are trained, easy to hard.
# Stage 0: scripts/shift-set.py's pure-matching pairs (600 steps, as scripts/matching-pretrain.sh:
# the network learns to match at all). Stage 1: "things" scenes (`s3m synth --kind things`:
# random solids, rich textures, disparities to 240 px) at the KITTI rig's native 1242x375, for
# matching; their pixels are unlabeled, so the segmentation head learns nothing there. From
# scratch, 1800 steps on them learned no matching (a flat disparity). Stage 2: street scenes at
# 1242x375 from the stage-1 weights, every class. Both through a real rig's faults (`--camera-effects`), cropped at CROP, with the
# trainer's scale augmentation: the whole disparity range of a KITTI-class rig at its native
# resolution. Then f32, f16 and int8 (calibrated on street frames) into OUT, and
# `s3m eval --per-frame` on the shared real frames next to OpenCV SGBM (scripts/sgbm.py).
#
# Resumable: rerun it after an interruption and it continues where it stopped (data already
# rendered is kept, a run continues from its last checkpoint). Stages 0 and 1 take about 1.4 h
# of both cores; their result is in the repository (models/stages/edge-things: the weights of
# stage 1's last checkpoint, without the optimiser's state), so that stage 2 starts from it
# where $OUT holds no stage-1 run of its own. RETRAIN_THINGS=1 trains stages 0 and 1 again.
# Env: DEVICE (any s3m-train --device; default tch-cpu, the fastest trainer on a CPU:
# scripts/trainer-device.sh), OUT (out/things-street), THINGS_STEPS (2000), STREET_STEPS (4000),
# FINE_STEPS (stage 3's, 2500; 0 leaves it out),
# CROP (192x448: on tch-cpu 1.41 s a step against 0.94 at 128x320, for 2.1 times the pixels and
# the context that disparities to 240 px need), THREADS (2), CARGO_TARGET_DIR (target).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/things-street}
THINGS_STEPS=${THINGS_STEPS:-2000}
STREET_STEPS=${STREET_STEPS:-4000}
FINE_STEPS=${FINE_STEPS:-2500}
CROP=${CROP:-192x448}
THREADS=${THREADS:-2}
DEVICE=${DEVICE:-tch-cpu}
SIZE=1242x375
bin=${CARGO_TARGET_DIR:-target}/release
. scripts/trainer-device.sh
cargo build -q --release -p s3m -p s3m-trainer "${TRAINER_FEATURES[@]}"
. scripts/recipe-lib.sh
# Each stage's data is rendered when the stage starts.
things_run=models/stages/edge-things
if [ -n "${RETRAIN_THINGS:-}" ] || [ -e "$OUT/things-run" ] || [ ! -f "$things_run/config.json" ]; then
  [ -f "$OUT/shift/.complete" ] || { python3 scripts/shift-set.py "$OUT/shift" --frames 1000 --size 256x96 \
    --max-disparity 47 --seed 2 && touch "$OUT/shift/.complete"; }
  CROP=64x192 train "$OUT/shift-run" 600 "$OUT/shift" --val-every 0
  synth "$OUT/things" --kind things --frames 2000 --seed 1 --size $SIZE --camera-effects
  train "$OUT/things-run" "$THINGS_STEPS" "$OUT/things" --init "$OUT/shift-run" \
    --val-fraction 0.02 --val-every 1000 --val-frames 10
  things_run=$OUT/things-run
fi
synth "$OUT/streets" --frames 1000 --seed 1 --size $SIZE --variation all --camera-effects
train "$OUT/street-run" "$STREET_STEPS" "$OUT/streets" --alpha 0.1 --init "$things_run" \
  --val-fraction 0.02 --val-every 1000 --val-frames 10
run="$OUT/street-run"
# Stage 3: the same streets again from stage 2's weights, a fresh schedule at half the rate: at
# the end of stage 2 both the EPE and the mIoU were still falling and rising (docs/results.md §9).
if [ "$FINE_STEPS" -gt 0 ]; then
  LR=1e-4 train "$OUT/fine-run" "$FINE_STEPS" "$OUT/streets" --alpha 0.1 --init "$run" \
    --val-fraction 0.02 --val-every 500 --val-frames 10
  run="$OUT/fine-run"
fi
$bin/s3m-train export --checkpoint "$run" --precision f32 --out "$OUT/edge-f32.safetensors"
$bin/s3m-train export --checkpoint "$run" --precision f16 --out "$OUT/edge-f16.safetensors"
$bin/s3m-train export --checkpoint "$run" --precision int8 --calib "$OUT/streets/training" \
  --calib-frames 32 --out "$OUT/edge-int8.safetensors"
# Held out: other seeds, at native and at half resolution, without camera effects.
synth "$OUT/test-1242" --frames 40 --seed 1000 --size $SIZE --variation all
synth "$OUT/test-640" --frames 40 --seed 1000 --size 640x192 --variation all
for t in test-1242 test-640; do
  $bin/s3m eval --model "$OUT/edge-int8.safetensors" --data "$OUT/$t/training" --jobs 2 | tee "$OUT/$t.int8.txt"
done
bash scripts/real-frames.sh "$OUT/edge-int8.safetensors" "$OUT/real"
