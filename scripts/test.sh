#!/usr/bin/env bash
# The project's test command (README.md and .ci/run call exactly this).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/main-crates.sh
# A cold run writes about 2.2 GB under target/. When the disk fills, the linker dies with SIGBUS
# and an LLVM "IO failure"; say why beforehand instead.
read -r free_mb mount < <(df -Pm . | awk 'NR == 2 { print $4, $6 }')
if [ "${free_mb:-0}" -lt 4096 ]; then
    echo "warning: only ${free_mb} MB free on ${mount}; a cold test run writes about 2.2 GB under target/" >&2
fi
# Each stage's wall time, for keeping CI under its 30 minutes.
lap_start=$SECONDS
lap() {
    echo "test.sh: $1 took $((SECONDS - lap_start)) s" >&2
    lap_start=$SECONDS
}
cargo fmt --all -- --check
cargo fmt --manifest-path fuzz/Cargo.toml -- --check
# Every crate's lints ([workspace.lints], and the core's no-panic denials), warnings as errors.
cargo clippy "${MAIN_CRATES[@]}" --all-targets -- -D warnings
CARGO_TARGET_DIR=target/ecu-host cargo clippy "${ECU_CRATES[@]}" --all-targets -- -D warnings
lap "fmt and clippy"
# firmware-sim (the no_std image's logic) and its host build first: the ECU tests of
# firmware-sim/tool (in the main run) reuse this build of the host image.
CARGO_TARGET_DIR=target/ecu-host cargo test "${ECU_CRATES[@]}"
lap "ECU host tests"
# It builds the tools' binaries too; the cross-crate tests run those (tests/src/lib.rs).
S3M_BINARIES_BUILT=1 cargo test "${MAIN_CRATES[@]}"
lap "main tests"
# The fuzz targets' committed corpora through the targets' bodies, on stable and without
# libFuzzer (fuzz/README.md): a workspace of its own, built in a target folder of its own.
CARGO_TARGET_DIR=target/fuzz cargo clippy --manifest-path fuzz/Cargo.toml --no-default-features --locked --all-targets -- -D warnings
CARGO_TARGET_DIR=target/fuzz cargo test --manifest-path fuzz/Cargo.toml --no-default-features --locked
lap "fuzz corpora"
# The backends CI cannot run, type-checked beside the QEMU stages below (emulation leaves a
# core idle; at the lowest priority the check got almost no CPU); waited for at the end.
backends_log=target/check-backends.log
bash scripts/check-backends.sh >"$backends_log" 2>&1 &
backends=$!
trap 'kill "$backends" 2>/dev/null || true' EXIT
# The core's suite on aarch64 under qemu-user: the NEON kernels against their portable twins.
bash scripts/test-aarch64.sh
lap "aarch64 core suite"
bash scripts/audit-no-std.sh
bash firmware-sim/canary.sh
# The image end to end (host build, and the aarch64 image under QEMU where they install).
bash firmware-sim/run.sh
lap "no_std audit, canary and ECU image"
if ! wait "$backends"; then
    cat "$backends_log" >&2
    echo "scripts/check-backends.sh failed (log above)" >&2
    exit 1
fi
lap "waiting for the backends type-check"
echo "backends type-check: ok ($(grep -c '^    Checking' "$backends_log") crates checked)"
