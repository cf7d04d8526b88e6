#!/usr/bin/env bash
# The project's test command (README.md and .ci/run call exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo test --workspace --locked
bash scripts/audit-no-std.sh
bash firmware-sim/canary.sh
