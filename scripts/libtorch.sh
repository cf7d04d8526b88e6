#!/usr/bin/env bash
# LibTorch for the trainer's `tch` feature (`--device tch-cpu`, `tch-cuda:N`), from the PyTorch
# wheel on PyPI and nowhere else: a venv with torch 2.9.0 (the version tch 0.22 expects) and the
# CUDA runtime wheels it depends on (they load on a machine without a GPU too; about 4.5 GB).
# Prints the environment a build and a run need:
#   eval "$(bash scripts/libtorch.sh)"
#   cargo build --release -p s3m-trainer --features tch
# S3M_TORCH_VENV chooses the venv (default .venv-torch in the repository, git-ignored).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${S3M_TORCH_VENV:-$PWD/.venv-torch}
version=2.9.0
have() {
    "$venv/bin/python" -c "import torch, sys; sys.exit(torch.__version__.split('+')[0] != '$version')" 2>/dev/null
}
if ! have; then
    echo "libtorch.sh: installing torch==$version from PyPI into $venv" >&2
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "torch==$version" numpy >&2
    have || { echo "libtorch.sh: torch $version does not import from $venv" >&2; exit 1; }
fi
lib=$("$venv/bin/python" -c 'import os, torch; print(os.path.join(os.path.dirname(torch.__file__), "lib"))')
# torch-sys runs `python` (inside a venv) to find torch's headers and libraries.
echo "export VIRTUAL_ENV='$venv'"
echo "export PATH='$venv/bin':\"\$PATH\""
echo "export LIBTORCH_USE_PYTORCH=1"
echo "export LD_LIBRARY_PATH='$lib'\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
