"""Checks an exported ONNX model (onnx.checker, full check) and runs it in ONNX Runtime on one
thread over a raw RGB pair, writing its outputs as raw little-endian files into OUT:
disparity.f32, logits.f32, labels.u8 (those the graph has), and the median run time.

  python scripts/onnx-run.py MODEL.onnx LEFT.rgb RIGHT.rgb WIDTH HEIGHT OUT [RUNS]
"""
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort


def main(model, left, right, width, height, out, runs=1):
    width, height, runs = int(width), int(height), int(runs)
    onnx.checker.check_model(onnx.load(model), full_check=True)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    session = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    feeds = {}
    for name, path in (("left", left), ("right", right)):
        rgb = np.fromfile(path, dtype=np.uint8)
        if rgb.size != width * height * 3:
            sys.exit(f"{path}: {rgb.size} bytes, not {width}x{height}x3")
        feeds[name] = rgb.reshape(height, width, 3)
    names = [o.name for o in session.get_outputs()]
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        values = session.run(names, feeds)
        times.append(time.perf_counter() - start)
    suffix = {"disparity": "f32", "logits": "f32", "labels": "u8"}
    for name, v in zip(names, values):
        v.tofile(f"{out}/{name}.{suffix[name]}")
    times.sort()
    print(f"onnxruntime {ort.__version__}: {len(names)} outputs, median {times[len(times) // 2] * 1e3:.1f} ms over {runs} runs")


if __name__ == "__main__":
    if len(sys.argv) not in (7, 8):
        sys.exit(__doc__)
    main(*sys.argv[1:])
