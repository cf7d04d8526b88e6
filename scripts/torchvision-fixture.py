"""Writes the torchvision fixtures of trainer/tests/import/resnet.rs, with torchvision itself
(never with s3m): a ResNet-18 state dict as torchvision draws it, and its stage outputs on a
grey image replicated to three channels, the input E^D's folded stem is compared on.

    bash scripts/libtorch.sh >/dev/null        # torch 2.9.0 from PyPI in .venv-torch
    .venv-torch/bin/pip install --no-deps torchvision==0.24.0 pillow
    .venv-torch/bin/python scripts/torchvision-fixture.py trainer/tests/fixtures/torchvision

- `resnet18.pth`: `torchvision.models.resnet18(weights=None).state_dict()` (torchvision's
  initialisation, classifier head included, which the import must ignore), seed 19, saved as
  f16 to halve the file (23 MB); the reference forward runs in f32 on exactly those f16
  values. torchvision starts every batch norm at gamma 1, beta 0, mean 0, variance 1, which
  would hide a swapped or unapplied statistic, so they are drawn at random first
  (`scripts/torch_fixture.py`).
- `resnet18-stages.pth`: `grey` [1, 1, 64, 96] in [0, 1) and, for the 3-channel copy of it,
  `stem` (relu(bn1(conv1))), `layer1` (after the max-pool) … `layer4`, in f32.
"""

import pathlib
import sys

import torch
import torchvision

from torch_fixture import randomise_batch_norms

out = pathlib.Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
torch.manual_seed(19)
net = torchvision.models.resnet18(weights=None)
randomise_batch_norms(net)
net = net.half()
torch.save(net.state_dict(), out / "resnet18.pth")
net = net.float().eval()

grey = torch.rand(1, 1, 64, 96)
with torch.no_grad():
    x = grey.expand(1, 3, 64, 96)
    stages = {"grey": grey, "stem": net.relu(net.bn1(net.conv1(x)))}
    y = net.maxpool(stages["stem"])
    for name in ["layer1", "layer2", "layer3", "layer4"]:
        y = getattr(net, name)(y)
        stages[name] = y
torch.save({k: v.contiguous() for k, v in stages.items()}, out / "resnet18-stages.pth")
for k, v in stages.items():
    print(f"{k}: {list(v.shape)} max |x| {v.abs().max().item():.4g}")
