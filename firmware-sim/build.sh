#!/usr/bin/env bash
# Builds the s3m ECU image for aarch64-unknown-none with a weight file linked in:
#   firmware-sim/build.sh MODEL WIDTH HEIGHT
# Installs the Rust target (rustup) and QEMU (apt-get, Debian's qemu-system-arm) when they are
# missing and it can; says clearly when it cannot. Prints the ELF's path last.
# Then proves that no panic path is left in the image (panic-paths.py, on its disassembly).
# Exit: 0 built and panic-free; 3 the target cannot be installed (nothing built); 1 build
# error or a panic path left.
# S3M_ECU_NO_QEMU=1 skips the QEMU install (the image still builds). S3M_ECU_CPU (default
# cortex-a53, ARMv8.0) picks the core the image is for: cortex-a55 or cortex-a76 build it with
# dotprod (the int8 conv's sdot kernel), in target/ecu-dotprod. S3M_ECU_PROFILE=1 builds it
# with the per-layer instruction log (src/profile.rs), in a target folder of its own.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -eq 3 ] || { echo "usage: $0 MODEL WIDTH HEIGHT" >&2; exit 2; }
model=$(realpath "$1"); width=$2; height=$3
target=aarch64-unknown-none

if ! rustup target list --installed 2>/dev/null | grep -qx "$target"; then
  echo "build.sh: installing the Rust target $target (rustup)" >&2
  if ! rustup target add "$target" >&2; then
    echo "build.sh: CANNOT install $target with rustup: the aarch64 image is not built" >&2
    exit 3
  fi
fi
if [ "${S3M_ECU_NO_QEMU:-0}" != 1 ] && ! command -v qemu-system-aarch64 >/dev/null; then
  echo "build.sh: installing QEMU (apt-get install qemu-system-arm)" >&2
  if ! { command -v apt-get >/dev/null \
      && { [ "$(id -u)" = 0 ] || command -v sudo >/dev/null; } \
      && ${SUDO:-$([ "$(id -u)" = 0 ] || echo sudo)} apt-get update -qq >&2 \
      && DEBIAN_FRONTEND=noninteractive ${SUDO:-$([ "$(id -u)" = 0 ] || echo sudo)} \
           apt-get install -y -qq --no-install-recommends qemu-system-arm >&2; }; then
    echo "build.sh: CANNOT install QEMU (qemu-system-aarch64): the image builds but cannot run here" >&2
  fi
fi

# The image's boot maps its memory as Normal (src/bin/ecu/main.rs), where unaligned accesses
# are legal: without the target's conservative +strict-align, LLVM's vector code needs no
# byte-wise splitting (5 % of an int8 frame's instructions).
export RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=-strict-align"
case ${S3M_ECU_CPU:-cortex-a53} in
  cortex-a53|cortex-a72) ;;
  cortex-a55|cortex-a76)
    export RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+dotprod" CARGO_TARGET_DIR=target/ecu-dotprod ;;
  *) echo "build.sh: S3M_ECU_CPU=$S3M_ECU_CPU: not one of cortex-a53, cortex-a72, cortex-a55, cortex-a76" >&2; exit 2 ;;
esac
features=image
if [ "${S3M_ECU_PROFILE:-0}" = 1 ]; then
  features=image,profile
  export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target/ecu}-profile
fi
S3M_ECU_MODEL="$model" S3M_ECU_WIDTH="$width" S3M_ECU_HEIGHT="$height" \
  cargo build -q --release --locked --target "$target" -p s3m-firmware-sim --bin s3m-ecu --features $features >&2
elf="${CARGO_TARGET_DIR:-target}/$target/release/s3m-ecu"
if ! command -v llvm-objdump >/dev/null && ! find "$(rustc --print sysroot)" -name llvm-objdump | grep -q .; then
  echo "build.sh: installing llvm-objdump for the panic-path check (rustup component add llvm-tools)" >&2
  rustup component add llvm-tools >&2 || { echo "build.sh: CANNOT install llvm-objdump: the image is not checked" >&2; exit 1; }
fi
python3 firmware-sim/panic-paths.py "$elf" >&2
echo "$elf"
