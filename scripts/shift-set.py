#!/usr/bin/env python3
"""A pure-matching stereo set in the KITTI 2015 layout: each pair is a random texture and the
same texture shifted by a constant whole-pixel disparity d (left[x] = right[x - d]), with dense
ground truth d (0, invalid, in the d leftmost columns, which the right image does not see).
Nothing monocular predicts d here, so a stereo network learns it only by matching.
Usage: python3 scripts/shift-set.py OUT [--frames 200] [--size 192x96] [--max-disparity 23] [--cell 8]"""
import argparse
import pathlib

from pyneed import need

np = need("numpy", "numpy")
Image = need("PIL.Image", "Pillow")

ap = argparse.ArgumentParser()
ap.add_argument("out", type=pathlib.Path)
ap.add_argument("--frames", type=int, default=200)
ap.add_argument("--size", default="192x96", help="WxH")
ap.add_argument("--max-disparity", type=int, default=23)
ap.add_argument("--seed", type=int, default=0)
ap.add_argument("--cell", type=int, default=8, help="noise cell size (px) before bilinear smoothing")
args = ap.parse_args()
w, h = (int(v) for v in args.size.split("x"))
rng = np.random.default_rng(args.seed)
root = args.out / "training"
for sub in ["image_2", "image_3", "disp_occ_0", "disp_noc_0", "semantic"]:
    (root / sub).mkdir(parents=True, exist_ok=True)
margin = args.max_disparity + 1
for i in range(args.frames):
    d = int(rng.integers(1, args.max_disparity + 1))
    # Noise of `cell`-px cells, bilinearly smoothed: texture everywhere, no repeated pattern.
    c = args.cell
    base = rng.integers(0, 256, (-(-h // c), (w + margin) // c + 1, 3), dtype=np.uint8)
    tex = np.asarray(Image.fromarray(base).resize((base.shape[1] * c, base.shape[0] * c), Image.BILINEAR))[:h]
    name = f"{i:06d}_10.png"
    Image.fromarray(tex[:, :w]).save(root / "image_2" / name)
    Image.fromarray(tex[:, d : d + w]).save(root / "image_3" / name)
    disp = np.full((h, w), d * 256, np.uint16)
    disp[:, :d] = 0
    for sub in ["disp_occ_0", "disp_noc_0"]:
        Image.fromarray(disp).save(root / sub / name)
    # Every pixel "road" (Cityscapes label id 7), so the joint readers are satisfied too.
    Image.fromarray(np.full((h, w), 7, np.uint8)).save(root / "semantic" / name)
print(f"wrote {args.frames} pairs of {w}x{h} to {root}")
