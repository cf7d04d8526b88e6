#!/usr/bin/env bash
# The project's test command (README.md and .ci/run call exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
# firmware-sim (the no_std image's logic) and firmware-sim/host (its host build, defmt-decoder)
# in a cargo run of their own, so that their dependencies change no feature Burn shares; the
# ECU tests of firmware-sim/tool (below) reuse this build of the host image.
CARGO_TARGET_DIR=target/ecu-host cargo test -p s3m-firmware-sim -p s3m-ecu-host --locked
cargo test --workspace --exclude s3m-firmware-sim --exclude s3m-ecu-host --locked
bash scripts/audit-no-std.sh
bash firmware-sim/canary.sh
# The image end to end (host build, and the aarch64 image under QEMU where they install).
bash firmware-sim/run.sh
