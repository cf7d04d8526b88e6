#!/usr/bin/env bash
# Does the stereo branch learn to match? Trains a stereo-only preset on scripts/shift-set.py's
# pure-matching pairs (random textures, one constant disparity per pair), then runs the model
# on held-out pairs twice: with the true right image and with the left image as the right
# one. A network that matches gives each pair's own disparity and reacts to the swap; one that
# does not gives the same map for every pair (the set's median) either way.
# Env: OUT (default out/matching-check), STEPS (400), LR (2e-4), PRESET (edge; tiny is too small to
# learn it in 400 steps), CELL (8: the texture's noise cell in px; scripts/shift-set.py).
# Measured (edge, 1 thread, about 5 min): mean |error| 0.78 px against 5.60 for a constant, and
# 1.3-2.1 px with right = left. With every batch norm frozen and 50-100 px eraser boxes it gave
# 4.23 px (5.21 px and the same map for every pair with CELL=2).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/matching-check} STEPS=${STEPS:-400} LR=${LR:-2e-4} PRESET=${PRESET:-edge} CELL=${CELL:-8}
bin=target/release
. scripts/trainer-device.sh
cargo build -q --release -p s3m -p s3m-trainer "${TRAINER_FEATURES[@]}"
python3 scripts/shift-set.py "$OUT/train" --frames 200 --seed 0 --cell "$CELL" >/dev/null
python3 scripts/shift-set.py "$OUT/test" --frames 5 --seed 1 --cell "$CELL" >/dev/null
rm -rf "$OUT/run"
$bin/s3m-train train "${DEVICE_ARGS[@]}" --preset "$PRESET" --task stereo-only --data "$OUT/train/training" --format kitti2015 \
  --steps "$STEPS" --crop 64x128 --lr "$LR" --out "$OUT/run" --val-every 0 --checkpoint-every "$STEPS"
$bin/s3m-train export --checkpoint "$OUT/run" --precision f32 --out "$OUT/model.safetensors" >/dev/null
test_set="$OUT/test/training"
for left in "$test_set"/image_2/*.png; do
  id=$(basename "$left" .png)
  $bin/s3m infer --model "$OUT/model.safetensors" --left "$left" --right "$test_set/image_3/$id.png" --out "$OUT/infer/$id" >/dev/null
  $bin/s3m infer --model "$OUT/model.safetensors" --left "$left" --right "$left" --out "$OUT/infer/$id-same" >/dev/null
done
python3 - "$OUT" <<'PY'
import sys, pathlib
import numpy as np
from PIL import Image
out = pathlib.Path(sys.argv[1])
read = lambda p: np.asarray(Image.open(p), dtype=np.float64) / 256
rows = []
for gt in sorted((out / "test/training/disp_occ_0").glob("*.png")):
    d = read(gt).max()
    pred = np.median(read(out / "infer" / gt.stem / "disparity.png"))
    same = np.median(read(out / "infer" / f"{gt.stem}-same" / "disparity.png"))
    rows.append((d, pred))
    print(f"{gt.stem}: true {d:5.1f} px   predicted {pred:6.2f}   with right = left {same:6.2f}")
true, pred = np.array(rows).T
err = np.abs(true - pred).mean()
print(f"mean |error| {err:.2f} px; a constant (the median) would give {np.abs(true - np.median(true)).mean():.2f}")
if err > 1.0:
    print("the network does not match: its disparity is not the pairs' own")
    sys.exit(1)
print("the network matches")
PY
