#!/usr/bin/env python3
"""Flash and RAM of the STM32G4 images against their budgets.

Flash = the .bin image (vector table, header, code, constants, .data
initialisers, alignment); RAM = .data + .bss + the stack reserve the
linker keeps (.stack: 1.5 KiB for the application, sized by stack_report.py;
2 KiB for the bootloader). Targets from the issue: application <= 32 KiB flash
and 8 KiB RAM, bootloader <= 8 KiB flash. The hard limits (the memory
regions, and the bootloader's 8 KiB) are linker assertions; this report marks
a missed target with OVER and exits non-zero on it only with --strict.

Usage: size_report.py [--strict] ARM_PREFIX BUILD_DIR CHIP...
"""
import os
import subprocess
import sys

BUDGET = {"app": (32 * 1024, 8 * 1024), "bl": (8 * 1024, None)}


def sections(prefix: str, elf: str) -> dict[str, tuple[int, int]]:
    out = subprocess.run([prefix + "objdump", "-h", elf], check=True, capture_output=True, text=True).stdout
    res = {}
    lines = out.splitlines()
    for i, ln in enumerate(lines):
        t = ln.split()
        if len(t) >= 7 and t[0].isdigit():
            flags = lines[i + 1] if i + 1 < len(lines) else ""
            res[t[1]] = (int(t[2], 16), ("LOAD" in flags) * 1)
    return res


def measure(prefix: str, elf: str) -> tuple[int, int]:
    s = sections(prefix, elf)
    flash = os.path.getsize(elf[:-4] + ".bin")
    ram = sum(s.get(n, (0, 0))[0] for n in (".data", ".bss", ".stack"))
    return flash, ram


def ram_objects(prefix: str, elf: str, n: int = 4) -> list[tuple[str, int]]:
    out = subprocess.run([prefix + "nm", "-S", "--size-sort", elf], check=True, capture_output=True, text=True).stdout
    objs = []
    for ln in out.splitlines():
        t = ln.split()
        if len(t) == 4 and t[2] in "bBdD" and t[0].startswith("2000"):
            objs.append((t[3], int(t[1], 16)))
    return sorted(objs, key=lambda o: -o[1])[:n]


def main() -> int:
    args = sys.argv[1:]
    strict = "--strict" in args
    args = [a for a in args if a != "--strict"]
    prefix, build, chips = args[0], args[1], args[2:]
    ok = True
    print(f"{'image':<22} {'flash B':>8} {'budget':>8} {'used':>6} {'RAM B':>7} {'budget':>7} {'used':>6}")
    for chip in chips:
        for kind, name in (("app", "acceldrive_app"), ("bl", "acceldrive_bl")):
            flash, ram = measure(prefix, f"{build}/{chip}/{name}.elf")
            fb, rb = BUDGET[kind]
            rb_s = f"{rb:>7}" if rb else f"{'-':>7}"
            ru_s = f"{100.0 * ram / rb:>5.1f}%" if rb else f"{'-':>6}"
            print(f"{chip + ' ' + kind:<22} {flash:>8} {fb:>8} {100.0 * flash / fb:>5.1f}% {ram:>7} {rb_s} {ru_s}")
            if kind == "app":
                print("  largest RAM objects: " + ", ".join(f"{n} {sz} B" for n, sz in ram_objects(prefix, f"{build}/{chip}/{name}.elf")))
            if flash > fb or (rb and ram > rb):
                print(f"  OVER target: {chip} {kind}" + (" (RAM)" if rb and ram > rb else "") + (" (flash)" if flash > fb else ""))
                ok = False
    return 0 if ok or not strict else 1


if __name__ == "__main__":
    sys.exit(main())
