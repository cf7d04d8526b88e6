#!/usr/bin/env bash
# On a machine with an NVIDIA GPU: the trainer built with CubeCL CUDA (and LibTorch CUDA with
# TCH=1, scripts/libtorch.sh), `edge` training timed at batch 1 and 8 next to flex, the `paper`
# preset timed at the paper's crop in f32, bf16 and f16 (mixed precision), and a short `paper` run (320x1024 crops, batch 3, the paper's
# AdamW and one-cycle schedule) on synthetic KITTI-size scenes. Everything it prints goes to
# OUT/gpu.txt, for docs/results.md. Resumable (the run continues from its checkpoint).
# Env: GPU (index, default 0), OUT (default out/gpu), PAPER_STEPS (default 100), TCH (0).
set -euo pipefail
cd "$(dirname "$0")/.."
GPU=${GPU:-0}
OUT=${OUT:-out/gpu}
PAPER_STEPS=${PAPER_STEPS:-100}
mkdir -p "$OUT"
log="$OUT/gpu.txt"
nvidia-smi -L >"$log" || { echo "gpu.sh: no NVIDIA GPU here (nvidia-smi -L failed)" >&2; exit 1; }
features=cuda
devices=(--device flex --device "cuda:$GPU")
if [ "${TCH:-0}" = 1 ]; then
    eval "$(bash scripts/libtorch.sh)"
    features=cuda,tch
    devices+=(--device "tch-cuda:$GPU")
fi
cargo build -q --release -p s3m -p s3m-trainer --features "$features"
bin=target/release
for batch in 1 8; do
    $bin/s3m-train bench --preset edge --crop 128x320 --batch "$batch" --steps 10 "${devices[@]}" | tee -a "$log"
done
gpus=("${devices[@]:2}")
$bin/s3m-train bench --preset paper --crop 320x1024 --batch 3 --steps 5 "${gpus[@]}" \
    --precision f32 --precision bf16 --precision f16 | tee -a "$log"
data="$OUT/data"
[ -d "$data/training" ] || $bin/s3m synth --out "$data" --frames 200 --seed 1 --size 1242x375 --variation all >/dev/null
run="$OUT/paper-run"
start=$(date +%s)
if [ -f "$run/latest" ]; then
    $bin/s3m-train train --device "cuda:$GPU" --resume "$run"
else
    $bin/s3m-train train --device "cuda:$GPU" --preset paper --data "$data/training" --format kitti2015 \
        --steps "$PAPER_STEPS" --crop 320x1024 --batch 3 --lr 2e-4 --val-every 0 --checkpoint-every 50 --out "$run"
fi
echo "paper run: $PAPER_STEPS steps (320x1024, batch 3) ended after $(($(date +%s) - start)) s in this call; last step: $(tail -1 "$run/log.jsonl")" | tee -a "$log"
