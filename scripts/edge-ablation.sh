#!/usr/bin/env bash
# The paper's comparison in miniature (issue 3): `edge` joint, stereo-only, segmentation-only and
# joint without SCG (α = 0) on the same synthetic set, each with the same CPU budget (BUDGET_S
# CPU seconds, 1890 = 30 min + 5 %): steps per variant = budget / that variant's CPU seconds per
# training step, so the cheaper single-task branches get more steps. The per-step costs are
# measured (user CPU time / steps of a one-thread run at CROP, 2026-12-14, this 2-core machine:
# joint 4.56 s, stereo-only 2.72 s, segmentation-only 2.96 s); `s3m-train bench` times wall
# clock, which over-counted them. Two variants run at a time, one thread each; cpu-time.txt
# records what each really used. Then every run is evaluated on held-out scenes (another seed)
# at full frame. Env: BUDGET_S, SIZE (render WxH), CROP (HxW), LR, OUT.
# A killed run continues from its last checkpoint when the script is started again.
set -euo pipefail
cd "$(dirname "$0")/.."
BUDGET_S=${BUDGET_S:-1890}
SIZE=${SIZE:-640x192}
CROP=${CROP:-160x320}
LR=${LR:-0.001}
OUT=${OUT:-out/edge-ablation}
cargo build -q --release -p s3m-tools -p s3m-trainer
bin=target/release
export RAYON_NUM_THREADS=1
# 240 frames, the last 40 of which the loop holds out for validation: 200 training frames.
[ -d "$OUT/train/training" ] || $bin/s3m synth --out "$OUT/train" --frames 240 --seed 1 --size "$SIZE" --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size "$SIZE" --variation all
declare -A task=([joint]=joint [stereo-only]=stereo-only [segmentation-only]=segmentation-only [joint-no-scg]=joint)
declare -A alpha=([joint]=0.1 [stereo-only]=0.1 [segmentation-only]=0.1 [joint-no-scg]=0)
declare -A step_s=([joint]=4.56 [stereo-only]=2.72 [segmentation-only]=2.96)
steps_for() { # variant → steps filling the budget
  python3 -c "import math; print(math.ceil($BUDGET_S / ${step_s[${task[$1]}]}))"
}
train() { # variant
  local v=$1 run="$OUT/runs/$1"
  mkdir -p "$OUT/runs"
  if [ -f "$run/latest" ]; then
    /usr/bin/time -f "$v: %U s user, %e s wall" -a -o "$OUT/cpu-time.txt" $bin/s3m-train train --resume "$run"
  else
    local steps
    steps=$(steps_for "$v")
    echo "$v: $steps steps" >>"$OUT/steps.txt"
    /usr/bin/time -f "$v: %U s user, %e s wall" -a -o "$OUT/cpu-time.txt" \
      $bin/s3m-train train --preset edge --data "$OUT/train/training" --format kitti2015 --steps "$steps" \
      --crop "$CROP" --lr "$LR" --task "${task[$v]}" --alpha "${alpha[$v]}" --out "$run" \
      --val-fraction 0.1666667 --val-every 100 --val-frames 10 --checkpoint-every 50
  fi >"$OUT/$v.train.log" 2>&1
}
for pair in "joint joint-no-scg" "stereo-only segmentation-only"; do
  for v in $pair; do train "$v" & done
  wait
done
: >"$OUT/results.txt"
for v in joint stereo-only segmentation-only joint-no-scg; do
  echo "== $v (held-out synthetic set, seed 1000, $SIZE)" | tee -a "$OUT/results.txt"
  $bin/s3m-train eval --checkpoint "$OUT/runs/$v" --data "$OUT/test/training" --format kitti2015 | tee -a "$OUT/results.txt"
done
