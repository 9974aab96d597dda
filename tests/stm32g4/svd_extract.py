#!/usr/bin/env python3
"""Extract register data from the `stm32g4` Rust crate (svd2rust output of ST's SVD).

The crate is the reference the register header
firmware/ports/stm32g4/stm32g4_regs.h is checked against (see check_regs.py).
svd2rust writes, for every chip module (src/stm32g431, src/stm32g474, ...):

  mod.rs          pub type RCC = crate::Periph<rcc::RegisterBlock, 0x4002_1000>;
                  pub enum Interrupt { ... FDCAN1_IT0 = 21, ... }
  rcc.rs          ///0x00 - Clock control register
                  pub const fn cr(&self) -> &CR {          (register offsets)
                  pub type CR = crate::Reg<cr::CRrs>;      (register type -> file)
  rcc/cr.rs       ///Bits 8:14 - ...   or   ///Bit 24 - ...
                  pub fn pllon(&self) -> ...               (field position, width)

Output, one fact per line, sorted (the committed extract is this text):
  periph CHIP NAME BASE_HEX MODULE
  reg    CHIP MODULE REG OFFSET_HEX
  field  CHIP MODULE REG FIELD POS WIDTH
  irq    CHIP NAME NUMBER

Core (ARMv7-M) registers are not in ST's SVD; they come from the cortex-m
crate: the addresses printed by tests/stm32g4/svdref (a host program reading
the crate's register-block layouts) and the crate's bit constants:
  core      PERIPH REG ADDRESS_HEX
  coreconst NAME VALUE_HEX           (e.g. SYST_CSR_ENABLE 0x00000001)

Usage: svd_extract.py STM32G4_CRATE_DIR CORTEX_M_CRATE_DIR CORE_ADDR_FILE OUT_FILE
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

CHIPS = ("stm32g431", "stm32g474")
# Peripheral instances the port uses (or may use); the extract holds only these
# so it stays small enough to commit. Add a name here and run `make stm32g4-svd`.
INSTANCES = (
    "RCC", "FLASH", "PWR", "GPIOA", "GPIOB", "GPIOC", "TIM1", "TIM2", "TIM6",
    "FDCAN1", "FDCAN", "USART2", "IWDG", "DAC1", "ADC1", "CRC", "DBGMCU", "SYSCFG", "TAMP",
)

RE_PERIPH = re.compile(r"pub type (\w+) = crate::Periph<(\w+)::RegisterBlock, (0x[0-9a-fA-F_]+)>;")
RE_IRQ = re.compile(r"^\s+(\w+) = (\d+),\s*$")
RE_REGDOC = re.compile(r"^\s*///(0x[0-9a-fA-F]+) - ")
RE_REGFN = re.compile(r"^\s*pub const fn (\w+)\(&self\) -> &(\w+) \{")
RE_REGTYPE = re.compile(r"pub type (\w+) = crate::Reg<(\w+)::\w+>;")
RE_REGUSE = re.compile(r"pub use crate::\w+::(\w+)::([A-Z]\w*);")  # register shared with another block
RE_FIELDDOC = re.compile(r"^\s*///Bits? (\d+)(?::(\d+))? - ")
RE_FIELDFN = re.compile(r"^\s*pub fn (\w+)\(&(?:mut )?self\)")


def parse_chip(src: Path, chip: str) -> list[str]:
    out: list[str] = []
    mod = (src / chip / "mod.rs").read_text()
    instances: dict[str, tuple[str, int]] = {}
    for m in RE_PERIPH.finditer(mod):
        instances[m.group(1)] = (m.group(2), int(m.group(3).replace("_", ""), 16))
    enum = mod[mod.index("pub enum Interrupt {"):]
    enum = enum[: enum.index("\n}")]
    for line in enum.splitlines():
        m = RE_IRQ.match(line)
        if m:
            out.append(f"irq {chip} {m.group(1)} {int(m.group(2))}")
    modules_done: set[str] = set()
    for name in INSTANCES:
        if name not in instances:
            continue
        module, base = instances[name]
        out.append(f"periph {chip} {name} 0x{base:08x} {module}")
        if module in modules_done:
            continue
        modules_done.add(module)
        out.extend(parse_module(src / chip, chip, module))
    return out


def parse_module(chipdir: Path, chip: str, module: str) -> list[str]:
    out: list[str] = []
    text = (chipdir / f"{module}.rs").read_text()
    types = reg_files(chipdir, module)
    lines = text.splitlines()
    pending: int | None = None
    for line in lines:
        m = RE_REGDOC.match(line)
        if m:
            pending = int(m.group(1), 16)
            continue
        m = RE_REGFN.match(line)
        if m and pending is not None:
            reg, typ = m.group(1), m.group(2)
            out.append(f"reg {chip} {module} {reg.upper()} 0x{pending:03x}")
            regfile = types.get(typ, chipdir / module / f"{typ.lower()}.rs")
            if regfile.exists():
                out.extend(parse_fields(regfile, chip, module, reg.upper()))
            pending = None
        elif line.strip().startswith("pub const fn"):
            pending = None  # array accessor (n: usize) or cluster: skipped
    return out


def reg_files(chipdir: Path, module: str) -> dict[str, Path]:
    """Register type name -> the file defining its fields (following `pub use`)."""
    text = (chipdir / f"{module}.rs").read_text()
    out = {m.group(1): chipdir / module / f"{m.group(2)}.rs" for m in RE_REGTYPE.finditer(text)}
    for m in RE_REGUSE.finditer(text):
        if m.group(2) not in out and m.group(1) != module:
            other = reg_files(chipdir, m.group(1))
            if m.group(2) in other:
                out[m.group(2)] = other[m.group(2)]
    return out


def parse_fields(regfile: Path, chip: str, module: str, reg: str) -> list[str]:
    seen: dict[str, tuple[int, int]] = {}
    pending: tuple[int, int] | None = None
    for line in regfile.read_text().splitlines():
        m = RE_FIELDDOC.match(line)
        if m:
            lo = int(m.group(1))
            hi = int(m.group(2)) if m.group(2) is not None else lo
            pending = (lo, hi - lo + 1)
            continue
        m = RE_FIELDFN.match(line)
        if m and pending is not None:
            seen[m.group(1).upper()] = pending
            pending = None
        elif line.strip() and not line.strip().startswith("#["):
            pending = None
    return [f"field {chip} {module} {reg} {f} {p} {w}" for f, (p, w) in seen.items()]


RE_CORECONST = re.compile(r"^\s*(?:pub )?const ((?:SCB|SYST|DCB)_\w+|CYCCNTENA): u32 = ([0-9a-fA-Fxb_ <]+);")


def parse_core(cortex_m: Path, addr_file: Path) -> list[str]:
    out = [ln.strip() for ln in addr_file.read_text().splitlines() if ln.startswith("core ")]
    for name in ("scb.rs", "syst.rs", "dcb.rs", "dwt.rs"):
        for line in (cortex_m / "src" / "peripheral" / name).read_text().splitlines():
            m = RE_CORECONST.match(line)
            if not m:
                continue
            expr = m.group(2).replace("_", "")
            parts = [p.strip() for p in expr.split("<<")]
            value = int(parts[0], 0) << (int(parts[1], 0) if len(parts) > 1 else 0)
            cname = "DWT_CTRL_CYCCNTENA" if m.group(1) == "CYCCNTENA" else m.group(1)
            out.append(f"coreconst {cname} 0x{value:08x}")
    return out


def main() -> int:
    if len(sys.argv) != 5:
        print(__doc__)
        return 2
    src = Path(sys.argv[1]) / "src"
    if not (src / "stm32g431" / "mod.rs").exists():
        print(f"svd_extract: {src} is not the stm32g4 crate's source (no stm32g431/mod.rs)")
        return 1
    version = Path(sys.argv[1]).name
    lines: list[str] = []
    for chip in CHIPS:
        lines.extend(parse_chip(src, chip))
    cortex_m = Path(sys.argv[2])
    lines.extend(parse_core(cortex_m, Path(sys.argv[3])))
    body = sorted(set(lines))
    Path(sys.argv[4]).write_text(f"# generated by tests/stm32g4/svd_extract.py from {version} and {cortex_m.name}; "
                                 "do not edit, run `make stm32g4-svd`\n" + "\n".join(body) + "\n")
    print(f"svd_extract: {len(body)} facts from {version} and {cortex_m.name} -> {sys.argv[4]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
