#!/usr/bin/env bash
# Proves that s3m-core links into a #![no_std] #![no_main] binary: no std, no alloc leaks in.
# libc is linked only for memset/memcpy, which the host target does not get from compiler-builtins.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo rustc -q -p s3m-firmware-sim --bin s3m-canary --features canary --release -- \
  -C panic=abort -C link-arg=-nostartfiles -C link-arg=-static -C link-arg=-lc -C relocation-model=static
echo "no_std canary linked: target/release/s3m-canary"
