#!/usr/bin/env python3
"""Opens an s3m weight file with Python's `safetensors` (the reference reader) and checks its
checksum with zlib: the file is readable outside s3m (decision 16).
Usage: pip install safetensors numpy && python3 scripts/python-reads-weights.py MODEL.safetensors"""
import json
import sys
import zlib

from safetensors import safe_open

path = sys.argv[1]
with safe_open(path, framework="numpy") as f:
    meta = f.metadata()
    names = list(f.keys())
    total = sum(f.get_tensor(n).size for n in names)
data = open(path, "rb").read()
at = data.index(b'"checksum":"crc32:') + len(b'"checksum":"crc32:')
crc = "%08x" % zlib.crc32(data[:at] + data[at + 8:])
cfg = json.loads(meta["config"])
print(f"{path}: {len(names)} tensors, {total} values, preset {cfg['preset']}, task {cfg['task']}, "
      f"precision {meta['precision']}, checksum {meta['checksum']} ({'ok' if crc == meta['checksum'][6:] else 'MISMATCH ' + crc})")
sys.exit(0 if crc == meta["checksum"][6:] else 1)
