"""ONNX Runtime on an exported s3m graph, one thread, as a small server (`s3m bench --onnx`,
`s3m-train bench --onnx` and the ONNX export's tests start it; the binaries carry this file
and write it next to the graph, tools/src/onnx.rs):

  python onnx_run.py MODEL.onnx WIDTH HEIGHT

Checks the model in full (onnx.checker), prints `ready`, then for each line `LEFT RIGHT OUT` on
standard input (raw RGB files of WIDTH x HEIGHT x 3 bytes, an output folder) runs the graph and
writes its outputs into OUT as raw little-endian files (disparity.f32, logits.f32, labels.u8:
those the graph has), answering `ok SECONDS` (the session's run alone) or `error: ...`.
"""
import sys
import time

import numpy as np
import onnx
import onnxruntime as ort

SUFFIX = {"disparity": "f32", "logits": "f32", "labels": "u8"}


def main(model, width, height):
    width, height = int(width), int(height)
    onnx.checker.check_model(onnx.load(model), full_check=True)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    session = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    names = [o.name for o in session.get_outputs()]
    print(f"ready onnxruntime {ort.__version__}", flush=True)
    for line in sys.stdin:
        try:
            left, right, out = line.split()
            feeds = {}
            for name, path in (("left", left), ("right", right)):
                rgb = np.fromfile(path, dtype=np.uint8)
                if rgb.size != width * height * 3:
                    raise ValueError(f"{path}: {rgb.size} bytes, not {width}x{height}x3")
                feeds[name] = rgb.reshape(height, width, 3)
            start = time.perf_counter()
            values = session.run(names, feeds)
            seconds = time.perf_counter() - start
            for name, v in zip(names, values):
                v.tofile(f"{out}/{name}.{SUFFIX[name]}")
            print(f"ok {seconds:.6f}", flush=True)
        except Exception as e:  # the caller reads the reason
            print(f"error: {e}", flush=True)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
