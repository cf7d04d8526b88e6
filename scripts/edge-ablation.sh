#!/usr/bin/env bash
# The paper's comparison in miniature: `edge` joint, stereo-only, segmentation-only and
# joint without SCG (α = 0), with the bundled model's recipe (scripts/bundled-model.sh): the same
# 1000 street scenes, 128x320 crops, lr 2e-4, the joint variants' and stereo-only's stage 2
# starting from a stage-1 matching pretrain of their own network (segmentation-only has nothing
# to match and starts from scratch). Each variant gets the same CPU budget (BUDGET_S CPU
# seconds): steps = budget / that variant's CPU seconds per step, so the cheaper single-task
# branches get more steps. The per-step costs are user CPU seconds per step (validations
# included) of one-thread runs of this recipe, two at a time on this 2-core machine (2026-12-15):
# joint 3.19 s (548 steps: 1746 s), stereo-only 1.40 s and segmentation-only 1.50 s (their first
# 250 steps); cpu-time.txt records what each run really used. Two variants run at a time, one
# thread each. scripts/edge-ablation-report.sh evaluates them. Env: BUDGET_S, OUT, DEVICE (flex).
# A killed run continues from its last checkpoint when the script is started again.
set -euo pipefail
cd "$(dirname "$0")/.."
BUDGET_S=${BUDGET_S:-1750}
SIZE=640x192
OUT=${OUT:-out/edge-ablation}
. scripts/trainer-device.sh
cargo build -q --release -p s3m -p s3m-trainer "${TRAINER_FEATURES[@]}"
bin=target/release
[ -d "$OUT/train/training" ] || $bin/s3m synth --out "$OUT/train" --frames 1000 --seed 1 --size $SIZE --variation all
[ -d "$OUT/test/training" ] || $bin/s3m synth --out "$OUT/test" --frames 40 --seed 1000 --size $SIZE --variation all
bash scripts/matching-pretrain.sh "$OUT"
export RAYON_NUM_THREADS=1
declare -A init=([joint]="--init $OUT/pretrain" [joint-no-scg]="--init $OUT/pretrain" [stereo-only]="--init $OUT/pretrain-stereo-only" [segmentation-only]=)
declare -A task=([joint]=joint [stereo-only]=stereo-only [segmentation-only]=segmentation-only [joint-no-scg]=joint)
declare -A alpha=([joint]=0.1 [stereo-only]=0.1 [segmentation-only]=0.1 [joint-no-scg]=0)
declare -A step_s=([joint]=3.19 [stereo-only]=1.40 [segmentation-only]=1.50)
steps_for() { # variant → steps filling the budget
  python3 -c "import math; print(math.ceil($BUDGET_S / ${step_s[${task[$1]}]}))"
}
train() { # variant
  local v=$1 run="$OUT/runs/$1"
  mkdir -p "$OUT/runs"
  if [ -f "$run/latest" ]; then
    /usr/bin/time -f "$v: %U s user, %e s wall" -a -o "$OUT/cpu-time.txt" $bin/s3m-train train "${DEVICE_ARGS[@]}" --resume "$run"
  else
    local steps
    steps=$(steps_for "$v")
    echo "$v: $steps steps" >>"$OUT/steps.txt"
    /usr/bin/time -f "$v: %U s user, %e s wall" -a -o "$OUT/cpu-time.txt" \
      $bin/s3m-train train "${DEVICE_ARGS[@]}" --preset edge --data "$OUT/train/training" --format kitti2015 --steps "$steps" \
      --crop 128x320 --lr 2e-4 --task "${task[$v]}" --alpha "${alpha[$v]}" --out "$run" ${init[$v]} \
      --val-fraction 0.04 --val-every 250 --val-frames 10 --checkpoint-every 50
  fi >"$OUT/$v.train.log" 2>&1
}
for pair in "joint joint-no-scg" "stereo-only segmentation-only"; do
  [[ $pair != stereo-only* ]] || bash scripts/matching-pretrain.sh "$OUT" stereo-only
  for v in $pair; do train "$v" & done
  wait
done
