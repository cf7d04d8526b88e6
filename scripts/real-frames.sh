#!/usr/bin/env bash
# Issue 18's measure: a model against OpenCV SGBM (scripts/sgbm.py) on the four shared real
# frames with disparity ground truth (KITTI 2015 000000_10, KITTI 2012 000000_10,
# FlyingThings3D TRAIN/A/0000/0006 and TRAIN/B/0749/0015), each at its own resolution, valid GT
# below 192 px: each frame's EPE and D1, then the mean of the four (every frame weighs the same).
# Everything comes from `s3m eval --per-frame --json` and `s3m score --per-frame --json`.
# Usage: real-frames.sh MODEL OUT; writes OUT/*.json, OUT/real-frames.md (also printed) and
# each frame's error map (`--error-maps`) for both in OUT/errors-{model,sgbm}/FORMAT/.
set -euo pipefail
cd "$(dirname "$0")/.."
model=${1:?usage: real-frames.sh MODEL OUT}
out=${2:?usage: real-frames.sh MODEL OUT}
bin=${CARGO_TARGET_DIR:-target}/release
shared=../shared/data
[ -d "$shared" ] || { echo "real-frames.sh: $shared is absent: no real frames to measure on" >&2; exit 1; }
cargo build -q --release -p s3m
mkdir -p "$out"
for set in kitti2015:$shared/kitti2015/training kitti2012:$shared/kitti2012/training flyingthings3d:$shared/flyingthings3d; do
  format=${set%%:*} root=${set#*:}
  $bin/s3m eval --model "$model" --data "$root" --format "$format" --per-frame --json \
    --error-maps "$out/errors-model/$format" >"$out/$format.model.json"
  python3 scripts/sgbm.py "$root" "$out/sgbm-$format" --format "$format" >/dev/null
  $bin/s3m score --pred "$out/sgbm-$format" --gt "$root" --format "$format" --per-frame --json \
    --error-maps "$out/errors-sgbm/$format" >"$out/$format.sgbm.json"
done
python3 - "$out" "$model" <<'EOF' | tee "$out/real-frames.md"
import json, pathlib, sys
out, model = pathlib.Path(sys.argv[1]), sys.argv[2]
rows = []
for fmt in ["kitti2015", "kitti2012", "flyingthings3d"]:
    m = json.loads((out / f"{fmt}.model.json").read_text())["per_frame"]
    s = json.loads((out / f"{fmt}.sgbm.json").read_text())["per_frame"]
    for a, b in zip(m, s):
        rows.append((f"{fmt} {a['frame']}", a, b))
print(f"| frame | {model} EPE / D1 | SGBM EPE / D1 |")
print("|---|---|---|")
for name, a, b in rows:
    print(f"| {name} | {a['epe']:.3f} px / {a['d1']:.2f} % | {b['epe']:.3f} px / {b['d1']:.2f} % |")
mean = lambda i, k: sum(r[i][k] for r in rows) / len(rows)
print(f"| mean of the {len(rows)} | {mean(1, 'epe'):.3f} px / {mean(1, 'd1'):.2f} % | {mean(2, 'epe'):.3f} px / {mean(2, 'd1'):.2f} % |")
EOF
