#!/usr/bin/env bash
# The paper's own training (Sect. IV-B), one command for a user with the data and a GPU:
#   DEVICE=cuda:0 bash scripts/paper-recipe.sh VKITTI2_ROOT KITTI2015_ROOT
# VKITTI2_ROOT holds the SceneNN folders; KITTI2015_ROOT is the `training` folder.
# Two runs, one per dataset, as the paper trains and evaluates them (their class tables differ:
# 15 and 19 classes, so one cannot start from the other): the `paper` preset, batch 1, crops
# 320x1024 (the paper's 1000x320 rounded to the decoder's multiple of 32, decision 13), AdamW
# (lr 2e-4, weight decay 1e-5, eps 1e-8) with the one-cycle schedule, 100K steps on vKITTI2
# (200 of its frames held out, as the paper's 500/200 split) and 20K on KITTI 2015 (30 % held
# out, the paper's 70/30). The held-out frames' figures are the `"split":"val"` lines of each
# run's log.jsonl (every VAL_EVERY steps); eval.txt is `s3m-train eval` over the whole set. Resumable: rerun it and each run continues from its last checkpoint.
# Env: DEVICE (default cuda:0), OUT (default out/paper), VKITTI2_STEPS, KITTI_STEPS, PRESET,
# CROP, VAL_EVERY (shorten them for a dry run), PRECISION (f32, the default, as the paper does
# not say otherwise; bf16 or f16 for mixed precision on a GPU with tensor cores: README).
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 2 ] || { echo "usage: DEVICE=cuda:0 bash scripts/paper-recipe.sh VKITTI2_ROOT KITTI2015_ROOT" >&2; exit 2; }
DEVICE=${DEVICE:-cuda:0}
OUT=${OUT:-out/paper}
PRESET=${PRESET:-paper}
CROP=${CROP:-320x1024}
VAL_EVERY=${VAL_EVERY:-5000}
PRECISION=${PRECISION:-f32}
. scripts/trainer-device.sh
cargo build -q --release -p s3m-trainer "${TRAINER_FEATURES[@]}"
bin=target/release
run() { # name data format steps val_fraction
  local dir="$OUT/$1"
  if [ -f "$dir/latest" ]; then
    $bin/s3m-train train "${DEVICE_ARGS[@]}" --resume "$dir"
  else
    $bin/s3m-train train "${DEVICE_ARGS[@]}" --preset "$PRESET" --data "$2" --format "$3" --steps "$4" \
      --crop "$CROP" --batch 1 --lr 2e-4 --alpha 0.1 --val-fraction "$5" --val-every "$VAL_EVERY" \
      --val-frames 200 --checkpoint-every 1000 --precision "$PRECISION" --out "$dir"
  fi
  $bin/s3m-train eval "${DEVICE_ARGS[@]}" --checkpoint "$dir" --data "$2" --format "$3" | tee "$dir/eval.txt"
}
run vkitti2 "$1" vkitti2 "${VKITTI2_STEPS:-100000}" 0.286
run kitti2015 "$2" kitti2015 "${KITTI_STEPS:-20000}" 0.3
