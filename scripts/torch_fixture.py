"""What the fixture scripts (scripts/*-fixture.py) share: run with the venv's python, which
finds this module beside them."""

import torch


def randomise_batch_norms(net):
    """PyTorch starts every batch norm at gamma 1, beta 0, mean 0, variance 1, which would hide
    a swapped or unapplied statistic in a comparison: draw them instead."""
    with torch.no_grad():
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 2.0)
