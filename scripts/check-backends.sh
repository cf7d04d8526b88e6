#!/usr/bin/env bash
# `cargo check` of the trainer with the backends CI cannot build or run (trainer/src/device.rs):
# CubeCL CUDA and wgpu/Vulkan, and LibTorch. Type-checking needs none of their native parts:
# DOCS_RS=1 makes cubecl-llvm's build scripts skip fetching LLVM (from GitHub, unreachable
# here), and `tch-typecheck` puts torch-sys in its doc-only mode (no LibTorch). A real build
# of these features runs on a machine with the GPU (scripts/gpu.sh) or LibTorch
# (scripts/libtorch.sh). Its own target folder: the features change most of Burn. Build scripts
# and proc-macros at opt-level 0 (the workspace builds dependencies at 2, which a check does
# not need): about 8 CPU minutes cold on 2 cores instead of 17.
set -euo pipefail
cd "$(dirname "$0")/.."
DOCS_RS=1 CARGO_TARGET_DIR=target/check-backends \
    cargo check --locked -p s3m-trainer --lib --features cuda,vulkan,tch-typecheck \
    --config 'profile.dev.package."*".opt-level=0'
