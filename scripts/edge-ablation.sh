#!/usr/bin/env bash
# The paper's comparison in miniature (issue 3): `edge` joint, stereo-only, segmentation-only and
# joint without SCG, trained with the same budget on the same synthetic set, then evaluated on
# held-out synthetic scenes (another seed). Env: STEPS (per variant), FRAMES, CROP, OUT.
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-150}
FRAMES=${FRAMES:-240}
CROP=${CROP:-320x640}
OUT=${OUT:-out/edge-ablation}
cargo build -q --release -p s3m-tools -p s3m-trainer
bin=target/release
[ -d "$OUT/train/training" ] || $bin/s3m synth --out "$OUT/train" --frames "$FRAMES" --seed 1 --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --variation all
declare -A flags=([joint]="" [stereo-only]="--task stereo-only" [segmentation-only]="--task segmentation-only" [joint-no-scg]="--alpha 0")
for v in joint stereo-only segmentation-only joint-no-scg; do
  run="$OUT/runs/$v"
  if [ -f "$run/latest" ]; then
    $bin/s3m-train train --resume "$run"
  else
    # shellcheck disable=SC2086
    $bin/s3m-train train --preset edge --data "$OUT/train/training" --format kitti2015 --steps "$STEPS" \
      --crop "$CROP" --out "$run" --val-every 50 --checkpoint-every 25 ${flags[$v]}
  fi
  echo "== $v (held-out synthetic set)" | tee -a "$OUT/results.txt"
  $bin/s3m-train eval --checkpoint "$run" --data "$OUT/test/training" --format kitti2015 | tee -a "$OUT/results.txt"
done
