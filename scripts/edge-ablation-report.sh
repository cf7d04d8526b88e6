#!/usr/bin/env bash
# The report of scripts/edge-ablation.sh: every run exported (f32) and evaluated by the core
# (`s3m eval`) on the held-out synthetic scenes and on the shared real KITTI 2015 frame, next
# to OpenCV SGBM (scripts/sgbm.py), and the training curves. Env: OUT (as the ablation's).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/edge-ablation}
bin=target/release
cargo build -q --release -p s3m -p s3m-trainer
real=../shared/data/kitti2015/training
mkdir -p "$OUT/models"
report="$OUT/report.txt"
: >"$report"
python3 scripts/sgbm.py "$OUT/test/training" "$OUT/sgbm-test" >/dev/null
{
  echo "== OpenCV SGBM (held-out synthetic set)"
  $bin/s3m score --pred "$OUT/sgbm-test" --gt "$OUT/test/training"
} | tee -a "$report"
if [ -d "$real" ]; then
  python3 scripts/sgbm.py "$real" "$OUT/sgbm-real" >/dev/null
  { echo "== OpenCV SGBM (real KITTI 2015 000000_10)"; $bin/s3m score --pred "$OUT/sgbm-real" --gt "$real"; } | tee -a "$report"
else
  echo "SKIPPED: $real is absent (real-frame rows need the shared samples)" | tee -a "$report"
fi
for v in joint stereo-only segmentation-only joint-no-scg; do
  run="$OUT/runs/$v"
  [ -f "$run/latest" ] || { echo "SKIPPED: $run has no checkpoint yet" | tee -a "$report"; continue; }
  model="$OUT/models/edge-$v.safetensors"
  $bin/s3m-train export --checkpoint "$run" --precision f32 --out "$model" >/dev/null
  { echo "== edge $v, core f32 (held-out synthetic set)"; $bin/s3m eval --model "$model" --data "$OUT/test/training" --format kitti2015 --jobs 2; } | tee -a "$report"
  if [ -d "$real" ]; then
    { echo "== edge $v, core f32 (real KITTI 2015 000000_10)"; $bin/s3m eval --model "$model" --data "$real" --format kitti2015; } | tee -a "$report"
  fi
done
python3 scripts/loss-curve.py "$OUT"/runs/* | tee -a "$report"
echo "report: $report"
