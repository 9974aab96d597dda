#!/usr/bin/env python3
"""Worst-case stack of the STM32G4 application from GCC's call graph.

The application is compiled with -fcallgraph-info=su: one .ci file (VCG) per
source, giving each function's frame ("N bytes (static)") and its calls. The
worst stack is the deepest call chain of each context, summed over the
contexts that can be active at once (a higher priority preempts a lower one):

  thread   Reset_Handler -> main (MAIN: frames, parameters, storage)
  + SysTick_Handler (priority 15)           + its exception frame
  + TIM6_DAC_IRQHandler (priority 1, FAST)  + its exception frame
  + Default_Handler (HardFault/NMI)         + its exception frame

An exception frame with the FPU active is 26 words (104 B) plus 4 B of
alignment: 108 B per level. Functions outside the compiled sources (newlib:
memcpy, memset, expf, __aeabi_ldivmod ...) are charged LIB_B each (64 B;
their push/vpush instructions in the image use at most 48 B). An indirect call
(the bootloader core's flash operations) is charged the deepest of
g4_flash_program_dword / g4_flash_erase_page. A recursive or dynamically sized
frame makes the analysis fail rather than guess.

Usage: stack_report.py [--strict] ELF CI_DIR...  (prints the chains, the total and the
linker's .stack reserve; --strict exits non-zero when the reserve is below the
total plus 20 %).
"""
import glob
import re
import subprocess
import sys

LIB_B = 64
FRAME_B = 108
INDIRECT = ("g4_flash_program_dword", "g4_flash_erase_page")
CONTEXTS = (("thread (Reset_Handler)", "Reset_Handler", 0), ("SysTick (prio 15)", "SysTick_Handler", FRAME_B),
            ("TIM6 FAST (prio 1)", "TIM6_DAC_IRQHandler", FRAME_B), ("fault (Default_Handler)", "Default_Handler",
                                                                     FRAME_B))
MARGIN = 1.20


def load(dirs: list[str]) -> tuple[dict[str, tuple[int, str]], dict[str, set[str]]]:
    nodes: dict[str, tuple[int, str]] = {}
    edges: dict[str, set[str]] = {}
    for d in dirs:
        for f in glob.glob(d + "/*.ci"):
            for line in open(f, encoding="utf-8"):
                m = re.match(r'node: \{ title: "([^"]+)" label: "([^"]*)"', line)
                if m:
                    s = re.search(r"\\n(\d+) bytes \(([^)]*)\)", m.group(2))
                    if s:
                        nodes[m.group(1)] = (int(s.group(1)), s.group(2))
                    continue
                m = re.match(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"', line)
                if m:
                    edges.setdefault(m.group(1), set()).add(m.group(2))
    return nodes, edges


def main() -> int:
    args = sys.argv[1:]
    strict = "--strict" in args
    args = [a for a in args if a != "--strict"]
    elf, dirs = args[0], args[1:]
    nodes, edges = load(dirs)
    if not nodes:
        raise SystemExit(f"stack_report: no call-graph data in {dirs}")
    bad = [t for t, (_, kind) in nodes.items() if kind != "static"]
    if bad:
        raise SystemExit(f"stack_report: frames not of static size: {bad}")
    memo: dict[str, tuple[int, list[str]]] = {}
    external: set[str] = set()

    def depth(t: str, chain: tuple[str, ...] = ()) -> tuple[int, list[str]]:
        if t in chain:
            raise SystemExit("stack_report: recursion through " + " > ".join(chain + (t,)))
        if t in memo:
            return memo[t]
        if t not in nodes:
            external.add(t)
            return LIB_B, [t + f"(lib {LIB_B})"]
        best: tuple[int, list[str]] = (0, [])
        for c in edges.get(t, ()):
            if c == "__indirect_call":
                d = max((depth(x, chain + (t,)) for x in INDIRECT), key=lambda r: r[0])
            else:
                d = depth(c, chain + (t,))
            if d[0] > best[0]:
                best = d
        own = nodes[t][0]
        memo[t] = (own + best[0], [f"{t.split(':')[-1]}({own})"] + best[1])
        return memo[t]

    total = 0
    for name, root, frame in CONTEXTS:
        d, path = depth(root)
        total += d + frame
        print(f"  {name:<24} {d:>5} B + frame {frame:>3} B  via {' > '.join(path)}")
    out = subprocess.run(["arm-none-eabi-objdump", "-h", elf], capture_output=True, text=True, check=True).stdout
    reserve = 0
    for ln in out.splitlines():
        t = ln.split()
        if len(t) >= 3 and t[1] == ".stack":
            reserve = int(t[2], 16)
    need = int(total * MARGIN + 0.5)
    ok = reserve >= need
    print(f"  worst case {total} B (all four contexts nested); reserve {reserve} B = {reserve / total:.2f}x "
          f"(needs >= {MARGIN:.2f}x = {need} B): {'ok' if ok else 'TOO SMALL'}")
    return 0 if ok or not strict else 1


if __name__ == "__main__":
    sys.exit(main())
