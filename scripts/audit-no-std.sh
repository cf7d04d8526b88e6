#!/usr/bin/env bash
# Fails when anything in s3m-core's dependency tree, for a bare-metal target, enables `std` or
# `alloc` (cargo tree works without the target installed).
set -euo pipefail
cd "$(dirname "$0")/.."
tree=$(cargo tree -p s3m-core --target aarch64-unknown-none -e normal,features --prefix none)
if grep -E 'feature "(std|alloc)"' <<<"$tree"; then
  echo "s3m-core pulls in std or alloc through the features above" >&2
  exit 1
fi
echo "no_std audit: $(grep -c . <<<"$tree") dependency/feature lines of s3m-core, none enables std or alloc"
