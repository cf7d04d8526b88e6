#!/usr/bin/env bash
# The project's test command (README.md and .ci/run call exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
# firmware-sim is a no_std binary (panic=abort); canary.sh builds it
cargo test --workspace --exclude s3m-firmware-sim --locked
bash scripts/audit-no-std.sh
bash firmware-sim/canary.sh
