#!/usr/bin/env python3
"""Proves from an ECU image's disassembly that no panic path is left in the code it runs.

    firmware-sim/panic-paths.py ELF

The image's panic handler cannot reference an undefined symbol (the link-time proof) because
a few panic paths stay inside code the project does not own and the optimiser cannot remove:
serde-json-core's parser and core's float parsing (the stored config), core's sort (the
tensor table), crc, and core's formatting of error messages. This check is the equivalent
on the image's symbols: from the direct calls in the disassembly it finds every function
that can reach a panic entry point of core, treating those external functions as the only
accepted panic sources (ALLOWED), and fails if the entry point `ecu_main` can reach any other
one, printing the call chain. Exit 0: none; 1: panic paths found; 2: usage or tool error.
"""
import collections
import os
import re
import shutil
import subprocess
import sys

# core's panic entry points (what every panic, bounds check, unwrap or assert calls).
PANIC = re.compile(
    r"^(core::panicking::|core::option::(unwrap|expect)_failed|core::result::unwrap_failed"
    r"|core::slice::index::|core::str::slice_error_fail|core::slice::.*len_mismatch_fail"
    r"|core::cell::panic_already|__rustc::rust_begin_unwind)"
)
# Panic paths accepted in code s3m does not own (the module documentation says why).
ALLOWED = re.compile(
    r"serde_json_core|^core::num::dec2flt|^<core::num::dec2flt|^core::slice::sort"
    r"|^core::unicode|^crc::|^core::fmt|^<core::fmt|^core::str::|^<core::str"
)
ROOT = "ecu_main"


def objdump():
    tool = shutil.which("llvm-objdump")
    if tool:
        return tool
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], capture_output=True, text=True)
    for root, _, files in os.walk(sysroot.stdout.strip()):
        if "llvm-objdump" in files:
            return os.path.join(root, "llvm-objdump")
    sys.exit("panic-paths: no llvm-objdump (apt-get install llvm, or rustup component add llvm-tools)")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = subprocess.run(
        [objdump(), "-d", "-C", "--no-show-raw-insn", sys.argv[1]],
        capture_output=True, text=True, check=True,
    ).stdout
    calls = collections.defaultdict(set)
    cur = None
    for line in out.splitlines():
        m = re.match(r"^[0-9a-f]+ <(.*)>:$", line)
        if m:
            cur = m.group(1)
            continue
        m = re.search(r"\s(bl|b|b\.\w+|cbn?z|tbn?z)\s.*<(.*?)(\+0x[0-9a-f]+)?>$", line)
        if m and cur and m.group(2) != cur:
            calls[cur].add(m.group(2))
    if ROOT not in calls:
        sys.exit(f"panic-paths: no function {ROOT} in {sys.argv[1]}")
    # Breadth-first from the root; every reached function that calls a panic entry point,
    # with the chain that reaches it.
    parent = {ROOT: None}
    queue = collections.deque([ROOT])
    found = []
    while queue:
        f = queue.popleft()
        for g in sorted(calls.get(f, ())):
            if PANIC.search(g):
                found.append((f, g))
            elif g not in parent and not ALLOWED.search(g):
                parent[g] = f
                queue.append(g)
    for f, g in found:
        chain = [g]
        while f:
            chain.append(f)
            f = parent[f]
        print("panic path: " + "\n  <- ".join(c[:160] for c in chain))
    reached = len(parent)
    if found:
        print(f"panic-paths: {len(found)} calls of panic entry points reachable from {ROOT}")
        return 1
    print(f"panic-paths: no panic path from {ROOT} ({reached} functions reached)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
