#!/usr/bin/env python3
"""Fail when an image contains double-precision code.

The Cortex-M4F FPU is single precision; double arithmetic compiles to calls
of the soft-float helpers. Their names (both spellings, as objdump may label
an address with either alias): __aeabi_d* (dadd, dmul, d2f, d2iz, ...),
__aeabi_*2d (f2d, i2d, ui2d, l2d, ul2d) and the libgcc names containing "df"
(__adddf3, __muldf3, __floatsidf, __extendsfdf2, __truncdfsf2, __eqdf2, ...).

Usage: check_no_double.py OBJDUMP ELF...   (exit 1 and the helpers found)
"""
import re
import subprocess
import sys

DOUBLE = re.compile(r"<(__aeabi_d[a-z0-9]*|__aeabi_[a-z0-9]*2d|__[a-z0-9_]*df[a-z0-9_]*)>")


def main() -> int:
    objdump, elfs = sys.argv[1], sys.argv[2:]
    bad = 0
    for elf in elfs:
        text = subprocess.run([objdump, "-d", elf], check=True, capture_output=True, text=True).stdout
        hits = sorted(set(DOUBLE.findall(text)))
        if hits:
            print(f"check_no_double: double-precision code in {elf}: {' '.join(hits)}")
            bad += 1
    if bad == 0:
        print(f"check_no_double: no double-precision code in {len(elfs)} images")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
