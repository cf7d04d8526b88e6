#!/usr/bin/env bash
# The core's whole test suite on aarch64 Linux under qemu-user (issue 21): the NEON kernels
# against their portable twins, and everything else as on the host: the ARMv8.0 build on a
# Cortex-A53 (the smlal int8 kernel), and a build with dotprod enabled (what an ECU image for a
# Cortex-A55/A76 compiles: sdot fixed at build time; target/aarch64-dotprod, on QEMU's `max`
# CPU). Between them, the ARMv8.0 build's kernel tests (`ops::`) on `max`, where it chooses the
# sdot kernel at run time from the ID register (its networks' tests would repeat the dotprod
# build's under emulation). Installs Debian's
# qemu-user and the aarch64 cross toolchain, and the Rust target, when they are missing.
# Under CI=true a machine that cannot install them fails; elsewhere it says so and skips.
set -euo pipefail
cd "$(dirname "$0")/.."
missing() { ! command -v qemu-aarch64 >/dev/null || ! command -v aarch64-linux-gnu-gcc >/dev/null; }
if missing; then
  echo "test-aarch64.sh: installing qemu-user and gcc-aarch64-linux-gnu (apt-get)" >&2
  sudo=$([ "$(id -u)" = 0 ] || echo sudo)
  { $sudo apt-get update -qq && $sudo apt-get install -y -qq --no-install-recommends \
      qemu-user gcc-aarch64-linux-gnu libc6-dev-arm64-cross; } >&2 || true
fi
if missing || ! rustup target add aarch64-unknown-linux-gnu >&2; then
  echo "test-aarch64.sh: CANNOT run the aarch64 tests here (no qemu-user, cross gcc or target)" >&2
  [ "${CI:-}" = true ] && exit 1
  exit 0
fi
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
# The aarch64-only code (the NEON kernels) under the same lints as the host's.
cargo clippy -p s3m-core --locked --target aarch64-unknown-linux-gnu --all-targets -- -D warnings
for run in cortex-a53: max:ops::; do
  CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -cpu ${run%%:*} -L /usr/aarch64-linux-gnu" \
    cargo test -p s3m-core --locked --target aarch64-unknown-linux-gnu --lib -- ${run#*:}
done
export CARGO_TARGET_DIR=target/aarch64-dotprod RUSTFLAGS="-C target-feature=+dotprod"
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -cpu max -L /usr/aarch64-linux-gnu"
cargo clippy -p s3m-core --locked --target aarch64-unknown-linux-gnu --all-targets -- -D warnings
cargo test -p s3m-core --locked --target aarch64-unknown-linux-gnu --lib
