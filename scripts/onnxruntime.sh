#!/usr/bin/env bash
# ONNX Runtime and the ONNX checker for the ONNX export's tests and `s3m-train bench --onnx`, from PyPI
# into a venv of their own (default .venv-onnx in the repository, git-ignored; S3M_ONNX_VENV
# chooses another). Prints the venv's python:
#   python=$(bash scripts/onnxruntime.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${S3M_ONNX_VENV:-$PWD/.venv-onnx}
# The versions the export was checked with (onnx 1.24 knows opset 17's full check).
pins=(onnx==1.24.0 onnxruntime==1.32.0 numpy==2.4.6)
have() {
    "$venv/bin/python" -c "import onnx, onnxruntime, numpy, sys; sys.exit(onnx.__version__ != '1.24.0' or onnxruntime.__version__ != '1.32.0')" 2>/dev/null
}
# One install at a time: the ONNX tests call this in parallel, and two `venv` runs into one
# folder fail ("File exists"). The others wait here, then find the venv made.
mkdir -p "$(dirname "$venv")"
exec 9>"$venv.lock"
flock 9
if ! have; then
    echo "onnxruntime.sh: installing ${pins[*]} from PyPI into $venv" >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "${pins[@]}" >&2
    have || { echo "onnxruntime.sh: onnx and onnxruntime do not import from $venv" >&2; exit 1; }
fi
echo "$venv/bin/python"
