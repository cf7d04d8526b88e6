#!/usr/bin/env python3
"""OpenCV's semi-global block matching (SGBM) on a KITTI 2015, KITTI 2012 or FlyingThings3D set,
written in KITTI's result layout (`disp_0/<name>.png`, uint16 · 256) so `s3m score --format F`
scores it next to s3m's own predictions: <name> is the frame id for KITTI, `{index:06}_10` in
the reader's sorted order for FlyingThings3D. Pixels without a match are filled as KITTI's devkit
does (background interpolation along the row) unless --keep-holes. Installs
opencv-python-headless itself when it is missing.
Usage: python3 scripts/sgbm.py GT_ROOT OUT [--format kitti2015] [--max-disparity 192]"""
import argparse
import pathlib
import sys

from pyneed import need

cv2 = need("cv2", "opencv-python-headless")
np = need("numpy", "numpy")

ap = argparse.ArgumentParser()
ap.add_argument("data", type=pathlib.Path, help="the set's root, as s3m score --gt takes it")
ap.add_argument("--format", default="kitti2015", choices=["kitti2015", "kitti2012", "flyingthings3d"])
ap.add_argument("out", type=pathlib.Path)
ap.add_argument("--max-disparity", type=int, default=192)
ap.add_argument("--keep-holes", action="store_true", help="leave pixels without a match at 0")
args = ap.parse_args()


def fill_background(d):
    """KITTI's devkit rule for methods with holes: along each row, a pixel without a match gets
    the smaller (farther) of the nearest valid disparities to its left and right."""
    valid = d > 0
    filled = d.copy()
    for y in range(d.shape[0]):
        idx = np.flatnonzero(valid[y])
        if idx.size == 0:
            continue
        xs = np.arange(d.shape[1])
        right = idx[np.clip(np.searchsorted(idx, xs), 0, idx.size - 1)]
        left = idx[np.clip(np.searchsorted(idx, xs, side="right") - 1, 0, idx.size - 1)]
        both = np.minimum(d[y, left], d[y, right])
        filled[y] = np.where(valid[y], d[y], both)
    return filled

# The usual KITTI settings (OpenCV's stereo_match sample): 3×3 blocks, P1/P2 from the block
# size, the full disparity range (a multiple of 16), mode SGBM_3WAY.
block = 3
sgbm = cv2.StereoSGBM_create(
    minDisparity=0,
    numDisparities=(args.max_disparity + 15) // 16 * 16,
    blockSize=block,
    P1=8 * 3 * block * block,
    P2=32 * 3 * block * block,
    disp12MaxDiff=1,
    uniquenessRatio=10,
    speckleWindowSize=100,
    speckleRange=32,
    mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
)
out = args.out / "disp_0"
out.mkdir(parents=True, exist_ok=True)


def pairs():
    """(left, right, result name) of every frame, in the s3m readers' order."""
    if args.format == "flyingthings3d":
        pass_dir = args.data / "frames_cleanpass"
        if not pass_dir.is_dir():
            pass_dir = args.data / "frames_finalpass"
        # The reader's order: sequence folders sorted, then frames sorted.
        lefts = sorted(pass_dir.glob("*/*/*/left/*.png"), key=lambda p: (p.parent.parent, p.name))
        return [(p, p.parent.parent / "right" / p.name, f"{i:06d}_10.png") for i, p in enumerate(lefts)]
    left_dir, right_dir = ("colored_0", "colored_1") if args.format == "kitti2012" else ("image_2", "image_3")
    lefts = sorted((args.data / left_dir).glob("*_10.png"))
    return [(p, args.data / right_dir / p.name, p.name) for p in lefts]


lefts = pairs()
if not lefts:
    sys.exit(f"error: {args.data}: no {args.format} left images")
for left, right, name in lefts:
    l, r = cv2.imread(str(left)), cv2.imread(str(right))
    if l is None or r is None:
        sys.exit(f"error: cannot read {left if l is None else right}")
    d = sgbm.compute(l, r).astype(np.float32) / 16.0  # fixed point with 4 fractional bits
    if not args.keep_holes:
        d = fill_background(d)
    png = np.where(d > 0, np.clip(np.round(d * 256.0), 1, 65535), 0).astype(np.uint16)
    cv2.imwrite(str(out / name), png)
print(f"sgbm: {len(lefts)} pairs -> {out}")
