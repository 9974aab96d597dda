#!/usr/bin/env python3
"""Check firmware/ports/stm32g4/stm32g4_regs.h against the SVD-derived extract.

Every base address, register offset, bit field (position and width), field
array stride and interrupt number in the header must equal the data of the
`stm32g4` crate (both STM32G431 and STM32G474 where the item exists on both;
an item present on one chip only is checked on that chip and reported), and
the Cortex-M core registers must equal the cortex-m crate's. The macros are
read with the C preprocessor (`CC -dM -E`), so what is checked is what the
compiler sees. Naming rules: see the header's opening comment.

Usage: check_regs.py HEADER EXTRACT [CC]
Prints one line per mismatch and a closing 'N passed, N failed' line.
"""
from __future__ import annotations

import re
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

CORE_BLOCKS = ("SCB", "NVIC", "SYST", "FPU", "DWT", "DCB")
# header field name -> cortex-m constant (mask unless marked value)
CORE_FIELD_CONST = {
    "SCB_AIRCR_SYSRESETREQ": "SCB_AIRCR_SYSRESETREQ",
    "SCB_CPACR_FPU": "SCB_CPACR_FPU_MASK",
    "SYST_CSR_ENABLE": "SYST_CSR_ENABLE",
    "SYST_CSR_TICKINT": "SYST_CSR_TICKINT",
    "SYST_CSR_CLKSOURCE": "SYST_CSR_CLKSOURCE",
    "SYST_CSR_COUNTFLAG": "SYST_CSR_COUNTFLAG",
    "DWT_CTRL_CYCCNTENA": "DWT_CTRL_CYCCNTENA",
    "DCB_DEMCR_TRCENA": "DCB_DEMCR_TRCENA",
}
CORE_FIELD_VALUE = {"SCB_AIRCR_VECTKEY": "SCB_AIRCR_VECTKEY"}
RE_NUM = re.compile(r"^\(?\s*(0[xX][0-9a-fA-F]+|\d+)[uU]?[lL]?\s*\)?$")


class Extract:
    def __init__(self, path: Path) -> None:
        self.periph: dict[str, dict[str, tuple[int, str]]] = defaultdict(dict)  # chip -> inst -> (base, module)
        self.reg: dict[tuple[str, str, str], int] = {}
        self.field: dict[tuple[str, str, str, str], tuple[int, int]] = {}
        self.irq: dict[str, dict[str, int]] = defaultdict(dict)
        self.core: dict[tuple[str, str], int] = {}
        self.coreconst: dict[str, int] = {}
        for line in path.read_text().splitlines():
            if not line or line.startswith("#"):
                continue
            t = line.split()
            if t[0] == "periph":
                self.periph[t[1]][t[2]] = (int(t[3], 16), t[4])
            elif t[0] == "reg":
                self.reg[(t[1], t[2], t[3])] = int(t[4], 16)
            elif t[0] == "field":
                self.field[(t[1], t[2], t[3], t[4])] = (int(t[5]), int(t[6]))
            elif t[0] == "irq":
                self.irq[t[1]][t[2]] = int(t[3])
            elif t[0] == "core":
                self.core[(t[1], t[2])] = int(t[3], 16)
            elif t[0] == "coreconst":
                self.coreconst[t[1]] = int(t[2], 16)
        self.chips = sorted(self.periph)


def read_macros(header: Path, cc: str) -> tuple[dict[str, int], dict[str, str]]:
    out = subprocess.run([cc, "-dM", "-E", "-x", "c", str(header)], check=True,
                         capture_output=True, text=True).stdout
    own = set(re.findall(r"^\s*#define\s+(\w+)", header.read_text(), re.M))
    nums: dict[str, int] = {}
    strs: dict[str, str] = {}
    for line in out.splitlines():
        m = re.match(r"#define (\w+) (.*)$", line)
        if not m or m.group(1) not in own:
            continue
        name, val = m.group(1), m.group(2).strip()
        n = RE_NUM.match(val)
        if n:
            nums[name] = int(n.group(1), 0)
        elif val.startswith('"'):
            strs[name] = val.strip('"')
    return nums, strs


def main() -> int:
    if len(sys.argv) < 3:
        print(__doc__)
        return 2
    header, ext = Path(sys.argv[1]), Extract(Path(sys.argv[2]))
    cc = sys.argv[3] if len(sys.argv) > 3 else "gcc"
    nums, strs = read_macros(header, cc)
    passed = failed = 0
    notes: list[str] = []

    def ok(cond: bool, msg: str) -> None:
        nonlocal passed, failed
        if cond:
            passed += 1
        else:
            failed += 1
            print(f"FAIL {msg}")

    # Register blocks: prefix -> list of instances whose module holds its registers.
    blocks: dict[str, list[str]] = {}
    for name in nums:
        if name.endswith("_BASE"):
            blocks.setdefault(name[:-5], [name[:-5]])
    for name, val in strs.items():
        if name.endswith("_SVD"):
            blocks[name[:-4]] = val.split()
    for b in CORE_BLOCKS:
        blocks.pop(b, None)

    def chips_with(inst: str) -> list[str]:
        return [c for c in ext.chips if inst in ext.periph[c]]

    # 1. base addresses
    for name, val in nums.items():
        if not name.endswith("_BASE") or name[:-5] in CORE_BLOCKS:
            continue
        p = name[:-5]
        insts = blocks.get(p, [p])
        inst = insts[0] if len(insts) == 1 else p
        chips = chips_with(inst)
        ok(bool(chips), f"{name}: no SVD instance {inst}")
        for c in chips:
            ok(ext.periph[c][inst][0] == val,
               f"{name} = 0x{val:08x}, {c} SVD {inst} at 0x{ext.periph[c][inst][0]:08x}")

    # 2. register offsets (longest block prefix wins)
    prefixes = sorted(blocks, key=len, reverse=True)
    regs: dict[str, tuple[str, str]] = {}  # "B_R" -> (block, reg)
    for name, val in nums.items():
        if not name.endswith("_OFFSET"):
            continue
        stem = name[:-7]
        core = next((b for b in CORE_BLOCKS if stem.startswith(b + "_")), None)
        if core:
            reg = stem[len(core) + 1:]
            regs[stem] = (core, reg)
            addr = nums.get(core + "_BASE", 0) + val
            ref = ext.core.get((core, reg))
            ok(ref is not None and ref == addr,
               f"{name}: {core}_BASE + offset = 0x{addr:08x}, cortex-m {core}.{reg} = "
               + (f"0x{ref:08x}" if ref is not None else "missing"))
            continue
        b = next((p for p in prefixes if stem.startswith(p + "_")), None)
        if b is None:
            ok(False, f"{name}: no block prefix (define B_BASE or B_SVD)")
            continue
        reg = stem[len(b) + 1:]
        regs[stem] = (b, reg)
        found = 0
        for inst in blocks[b]:
            for c in chips_with(inst):
                mod = ext.periph[c][inst][1]
                ref = ext.reg.get((c, mod, reg))
                found += ref is not None
                ok(ref == val, f"{name} = 0x{val:03x}, {c} {inst}.{reg} "
                   + (f"at 0x{ref:03x}" if ref is not None else "missing"))
        ok(found > 0, f"{name}: register {reg} not in any SVD instance of {blocks[b]}")

    # 3. fields, field arrays
    rstems = sorted(regs, key=len, reverse=True)
    for name, pos in nums.items():
        if not name.endswith("_POS"):
            continue
        stem = name[:-4]
        width = nums.get(stem + "_WIDTH")
        ok(width is not None, f"{name}: missing {stem}_WIDTH")
        if width is None:
            continue
        rs = next((r for r in rstems if stem.startswith(r + "_")), None)
        if rs is None:
            ok(False, f"{name}: its register is not defined (no *_OFFSET)")
            continue
        b, reg = regs[rs]
        fld = stem[len(rs) + 1:]
        if b in CORE_BLOCKS:
            mask = ((1 << width) - 1) << pos
            if stem in CORE_FIELD_VALUE:
                v = nums.get(stem + "_VALUE")
                ref = ext.coreconst.get(CORE_FIELD_VALUE[stem])
                ok(v is not None and ref == (v << pos) and (v << pos) & ~mask == 0,
                   f"{stem}_VALUE << POS != cortex-m {CORE_FIELD_VALUE[stem]}")
            else:
                cname = CORE_FIELD_CONST.get(stem)
                ref = ext.coreconst.get(cname) if cname else None
                ok(ref == mask, f"{stem}: mask 0x{mask:08x}, cortex-m {cname} = "
                   + (f"0x{ref:08x}" if ref is not None else "missing"))
            continue
        m = re.match(r"^(.*?)(\d+)$", fld)
        stride = nums.get(f"{rs}_{m.group(1)}_STRIDE") if m else None
        hits = 0
        for inst in blocks[b]:
            for c in chips_with(inst):
                mod = ext.periph[c][inst][1]
                if stride is not None:
                    base_name, k = m.group(1), int(m.group(2))
                    members = {int(f[len(base_name):]): v for (cc_, md, rg, f), v in ext.field.items()
                               if cc_ == c and md == mod and rg == reg
                               and re.fullmatch(re.escape(base_name) + r"\d+", f)}
                    members = {n: v for n, v in members.items() if n >= k}
                    hits += bool(members)
                    ok(bool(members), f"{name}: no field array {base_name}{k}.. in {c} {inst}.{reg}")
                    for n, (p, w) in sorted(members.items()):
                        exp = pos + (n - k) * stride
                        ok(p == exp and w == width,
                           f"{rs}_{base_name}{n}: POS+STRIDE gives {exp}/{width}, {c} SVD {p}/{w}")
                    continue
                ref = ext.field.get((c, mod, reg, fld))
                if ref is None:
                    notes.append(f"{stem}: not on {c}")
                    continue
                hits += 1
                ok(ref == (pos, width), f"{stem} = pos {pos} width {width}, {c} SVD {ref[0]}/{ref[1]}")
        ok(hits > 0, f"{stem}: field {fld} not in the SVD of {blocks[b]}.{reg} on any chip")

    # 4. interrupts
    for name, val in nums.items():
        if name.startswith("IRQN_"):
            irq = name[5:]
            for c in ext.chips:
                ok(ext.irq[c].get(irq) == val, f"{name} = {val}, {c} SVD {ext.irq[c].get(irq)}")
    if "STM32G4_IRQ_COUNT" in nums:
        for c in ext.chips:
            ok(max(ext.irq[c].values()) + 1 == nums["STM32G4_IRQ_COUNT"],
               f"STM32G4_IRQ_COUNT = {nums['STM32G4_IRQ_COUNT']}, {c} SVD has {max(ext.irq[c].values()) + 1}")

    for n in notes:
        print(f"note {n}")
    print(f"check_regs: {header} against {sys.argv[2]}")
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
