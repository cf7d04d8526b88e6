#!/usr/bin/env bash
# Does a trained model use the right image? Runs `s3m infer` on one pair three times: with its
# right image, with right = left, and with the left image shifted 12 px as the right one. A model
# that matches gives three different maps (about 0 px and 12 px for the last two); one that has
# learned only a monocular prior gives the same map each time (mean |Δ| of a few hundredths).
# Usage: scripts/right-image-check.sh MODEL_OR_RUN LEFT RIGHT [GT_DISPARITY_PNG]
# A run folder is exported (f32, its latest checkpoint) first. Env: OUT (out/right-image-check).
set -euo pipefail
cd "$(dirname "$0")/.."
model=$1 left=$2 right=$3 gt=${4:-}
OUT=${OUT:-out/right-image-check}
bin=target/release
mkdir -p "$OUT"
if [ -d "$model" ]; then
  $bin/s3m-train export --checkpoint "$model" --precision f32 --out "$OUT/model.safetensors" >/dev/null
  model=$OUT/model.safetensors
fi
python3 - "$left" "$OUT/shifted.png" <<'PY'
import sys
import numpy as np
from PIL import Image
img = np.asarray(Image.open(sys.argv[1]).convert("RGB"))
# right[x] = left[x + 12]: every pixel's disparity is 12 px (the last 12 columns repeat the edge).
shifted = np.concatenate([img[:, 12:], np.repeat(img[:, -1:], 12, axis=1)], axis=1)
Image.fromarray(shifted).save(sys.argv[2])
PY
for case in true:$right same:$left shifted:$OUT/shifted.png; do
  $bin/s3m infer --model "$model" --left "$left" --right "${case#*:}" --out "$OUT/${case%%:*}" >/dev/null
done
python3 - "$OUT" "$gt" <<'PY'
import sys, pathlib
import numpy as np
from PIL import Image
out, gt = pathlib.Path(sys.argv[1]), sys.argv[2]
read = lambda p: np.asarray(Image.open(p), dtype=np.float64) / 256
d = {c: read(out / c / "disparity.png") for c in ["true", "same", "shifted"]}
for c, v in d.items():
    print(f"{c:8s} mean disparity {v.mean():7.3f} px")
print(f"mean |true - same| {np.abs(d['true'] - d['same']).mean():.3f} px, "
      f"|true - shifted| {np.abs(d['true'] - d['shifted']).mean():.3f} px")
if gt:
    g = read(gt)
    m = (g > 0) & (g < 192)
    e = np.abs(d["true"] - g)[m]
    print(f"against {gt}: EPE {e.mean():.3f} px, PEP>3 {100 * (e > 3).mean():.2f} %")
PY
