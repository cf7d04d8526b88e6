"""Writes RAFT-Stereo fixtures with the official code (never with s3m): random-weight
checkpoints of RAFT-Stereo's two geometries as its training script saves them (through
DataParallel, so every name carries `module.`), and the official forward's disparity on two
crops of the bundled sample, for the importer's tests (trainer/tests/import/raft_stereo.rs,
tests/tests/parity.rs).

The official code is not in this repository. Take princeton-vl/RAFT-Stereo at commit
6068c1a26f84f8132de10f60b2bc0ce61568e085 as a plain folder, then, with torch from PyPI:

    bash scripts/libtorch.sh >/dev/null         # torch 2.9.0 in .venv-torch
    .venv-torch/bin/pip install --no-deps pillow
    .venv-torch/bin/python scripts/raft-stereo-fixture.py RAFT_STEREO_DIR OUT_DIR

Geometries (the official demo's flags), with small hidden dims so that the files stay small:
- `realtime`: --shared_backbone --n_downsample 3 --n_gru_layers 2 --slow_fast_gru, 7 iterations.
- `sceneflow`: separate feature (instance norm) and context (batch norm) encoders,
  --n_downsample 2, 3 GRU levels, 32 iterations.
Both with the default reg correlation (4 levels, radius 4) and no mixed precision. Batch-norm
statistics and affine parameters are drawn at random (PyTorch starts them at 1, 0, 0, 1),
weights are rounded to f16 and saved so; the forward runs in f32 on exactly those values.

The tests use both geometries' files (trainer/tests/fixtures/raft-stereo/). Writes, per
geometry G: `G.pth` (the state dict) and `G-pairs.pth` with, per crop HxW of
samples/street (`64x128`, `96x320`): `HxW.left`, `HxW.right` ([1, 3, H, W], 0–255 floats)
and `HxW.disparity` ([1, 1, H, W], positive: minus the official flow's x).
"""

import argparse
import pathlib
import sys

import numpy as np
import torch
from PIL import Image

from torch_fixture import randomise_batch_norms

GEOMETRIES = {
    "realtime": dict(shared_backbone=True, n_downsample=3, n_gru_layers=2, slow_fast_gru=True, iters=7),
    "sceneflow": dict(shared_backbone=False, n_downsample=2, n_gru_layers=3, slow_fast_gru=False, iters=32),
}
CROPS = {"64x128": (64, 200, 64, 128), "96x320": (48, 160, 96, 320)}  # y, x, h, w


def args_for(g, hidden):
    return argparse.Namespace(
        hidden_dims=[hidden] * 3,
        corr_implementation="reg",
        shared_backbone=g["shared_backbone"],
        corr_levels=4,
        corr_radius=4,
        n_downsample=g["n_downsample"],
        context_norm="batch",
        slow_fast_gru=g["slow_fast_gru"],
        n_gru_layers=g["n_gru_layers"],
        mixed_precision=False,
    )


def main():
    p = argparse.ArgumentParser()
    p.add_argument("raft_stereo")
    p.add_argument("out")
    p.add_argument("--hidden", type=int, default=32)
    p.add_argument("--sample", default="samples/street")
    a = p.parse_args()
    sys.path.insert(0, a.raft_stereo)
    from core.raft_stereo import RAFTStereo

    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    images = {
        side: torch.from_numpy(np.array(Image.open(f"{a.sample}/{side}.png").convert("RGB"))).permute(2, 0, 1).float()[None]
        for side in ("left", "right")
    }
    for seed, (name, g) in enumerate(GEOMETRIES.items()):
        torch.manual_seed(19 + seed)
        net = RAFTStereo(args_for(g, a.hidden))
        randomise_batch_norms(net)
        wrapped = torch.nn.DataParallel(net.half())
        torch.save(wrapped.state_dict(), out / f"{name}.pth")
        net = net.float().eval()
        pairs = {}
        with torch.no_grad():
            for crop, (y, x, h, w) in CROPS.items():
                left = images["left"][:, :, y : y + h, x : x + w].contiguous()
                right = images["right"][:, :, y : y + h, x : x + w].contiguous()
                _, flow = net(left, right, iters=g["iters"], test_mode=True)
                disparity = -flow[:, :1].contiguous()
                pairs.update({f"{crop}.left": left, f"{crop}.right": right, f"{crop}.disparity": disparity})
                print(f"{name} {crop}: disparity {disparity.min().item():.3f} … {disparity.max().item():.3f} px")
        torch.save(pairs, out / f"{name}-pairs.pth")
        params = sum(t.numel() for t in wrapped.state_dict().values())
        print(f"{name}: {params} values, {(out / f'{name}.pth').stat().st_size} bytes")


if __name__ == "__main__":
    main()
