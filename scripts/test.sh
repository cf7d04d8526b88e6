#!/usr/bin/env bash
# The project's test command (README.md and .ci/run call exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/main-crates.sh
cargo fmt --all -- --check
# firmware-sim (the no_std image's logic) and its host build first: the ECU tests of
# firmware-sim/tool (in the main run) reuse this build of the host image.
CARGO_TARGET_DIR=target/ecu-host cargo test "${ECU_CRATES[@]}"
cargo test "${MAIN_CRATES[@]}"
bash scripts/audit-no-std.sh
bash firmware-sim/canary.sh
# The image end to end (host build, and the aarch64 image under QEMU where they install).
bash firmware-sim/run.sh
