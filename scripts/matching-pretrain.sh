#!/usr/bin/env bash
# Stage 1 of the edge recipes (scripts/bundled-model.sh, scripts/edge-ablation.sh): matching.
# On street scenes alone edge settles on a monocular prior (400 steps: the right image moves its
# disparity by 0.3 px; scripts/right-image-check.sh), so it first learns to match on
# pure-matching pairs (scripts/shift-set.py, disparities 1-47 px), as RAFT-Stereo starts from
# SceneFlow. Usage: matching-pretrain.sh DIR [TASK]: the pairs go to DIR/shift, the run to
# DIR/pretrain (TASK joint, the default) or DIR/pretrain-TASK (stereo-only): the `--init` of a
# stage 2 of the same task. Resumable. Env: PRETRAIN_STEPS (600), THREADS (2), DEVICE (flex).
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:?usage: matching-pretrain.sh DIR [TASK]}
task=${2:-joint}
PRETRAIN_STEPS=${PRETRAIN_STEPS:-600}
THREADS=${THREADS:-2}
bin=target/release
. scripts/trainer-device.sh
cargo build -q --release -p s3m-trainer "${TRAINER_FEATURES[@]}"
pre="$dir/pretrain"
[ "$task" = joint ] || pre="$dir/pretrain-$task"
[ -d "$dir/shift/training" ] || python3 scripts/shift-set.py "$dir/shift" --frames 1000 --size 256x96 --max-disparity 47 --seed 2
if [ -f "$pre/latest" ]; then
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --resume "$pre"
else
  RAYON_NUM_THREADS=$THREADS $bin/s3m-train train "${DEVICE_ARGS[@]}" --preset edge --data "$dir/shift/training" --format kitti2015 \
    --steps "$PRETRAIN_STEPS" --crop 64x192 --lr 2e-4 --task "$task" --out "$pre" --val-every 0 --checkpoint-every 100
fi
