#!/usr/bin/env python3
"""The ECU image's instructions by function: pcprof.c's block counts (address, instructions,
executions) attributed to the function whose symbol precedes each block's address.
   symbols.py ELF COUNTS [TOP]  (TOP functions, default 30; the objdump is the cross gcc's)"""
import bisect
import collections
import subprocess
import sys


def functions(elf):
    nm = subprocess.run(["aarch64-linux-gnu-nm", "-C", "-n", elf],
                        capture_output=True, text=True, check=True).stdout
    out = []
    for line in nm.splitlines():
        parts = line.split(" ", 2)
        if len(parts) == 3 and parts[1] in "tTwW":
            out.append((int(parts[0], 16), parts[2]))
    return out


def main():
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    elf, counts = sys.argv[1], sys.argv[2]
    top = int(sys.argv[3]) if len(sys.argv) == 4 else 30
    syms = functions(elf)
    starts = [a for a, _ in syms]
    by_function = collections.Counter()
    with open(counts) as f:
        for n, line in enumerate(f, 1):
            try:
                pc, insns, runs = line.split()
                pc, total = int(pc, 16), int(insns) * int(runs)
            except ValueError:
                sys.exit(f"{counts}:{n}: not 'address instructions executions': {line!r}")
            i = bisect.bisect_right(starts, pc) - 1
            by_function[syms[i] if i >= 0 else (0, "(before the first symbol)")] += total
    total = sum(by_function.values()) or 1
    print(f"  pcprof: {total / 1e9:.3f} G instructions, boot to exit")
    for (addr, name), v in by_function.most_common(top):
        print(f"  {v / 1e6:9.1f} M {100 * v / total:5.1f} %  {addr:x} {name[:100]}")


if __name__ == "__main__":
    main()
