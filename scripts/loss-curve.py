#!/usr/bin/env python3
"""Training curves of runs as a table: mean total loss (and its stereo / segmentation parts)
over windows of steps, from each run's log.jsonl. Usage: scripts/loss-curve.py RUN... [--window N]"""
import json
import sys

args = sys.argv[1:]
window = 50
if "--window" in args:
    i = args.index("--window")
    window = int(args[i + 1])
    del args[i : i + 2]
for run in args:
    steps = [json.loads(l) for l in open(f"{run}/log.jsonl") if '"loss"' in l]
    print(f"{run}: {len(steps)} steps")
    print(f"  {'steps':>9}  {'loss':>8}  {'stereo':>8}  {'seg':>7}  {'EPE px':>7}  {'mIoU %':>7}")
    for start in range(0, len(steps), window):
        part = steps[start : start + window]
        def mean(key, width, digits):
            values = [s[key] for s in part if s.get(key) is not None]
            return f"{sum(values) / len(values):{width}.{digits}f}" if values else f"{'-':>{width}}"

        print(f"  {part[0]['step']:>4}-{part[-1]['step']:<4}  {mean('loss', 8, 3)}  {mean('loss_stereo', 8, 3)}"
              f"  {mean('loss_segmentation', 7, 3)}  {mean('epe', 7, 2)}  {mean('miou', 7, 1)}")
