"""STM32G4 benchmarks (make bench): fast-tick instructions and image sizes.

1. Instructions per fast tick per joint (drv_fast_isr: encoder, velocity
   estimator, disturbance observer, acceleration control, current reference)
   - Cortex-M4F: tests/bench/bench_stm32g4_tick.c built with the images' compiler
     flags (-Os, hard float) is run on QEMU mps2-an386 with `-singlestep -d
     exec,nochain`; every executed instruction is one trace line, counted
     between the bench_mark_begin / bench_mark_end markers (an empty bracket is
     measured in the same run and subtracted). Deterministic: QEMU executes the
     same instructions on every run. The fake port of tests/firmware stands in
     for the board's port (its counter read and current write are a few
     instructions more than the STM32 register accesses).
   - Host: the same program for x86-64 (gcc -O2) under callgrind, drv_fast_isr
     inclusive Ir per call.
   Target (issue): <= 400 instructions per tick per joint on the Cortex-M4F,
   i.e. about 2.4 us at 170 MHz (at 1 cycle per instruction; flash wait
   states and FPU latencies add to that on hardware), < 3 % of a 10 kHz period.
2. Flash and RAM of application and bootloader against the targets
   (firmware/ports/stm32g4/size_report.py).

Usage: bench_stm32g4.py QEMU_ELF NM HOST_BIN ARM_PREFIX BUILD_STM32G4 CHIP...
"""
from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

METHODS = {0: "M", 1: "T", 2: "M/T", 3: "S"}
TRACE = re.compile(rb"^Trace \d+: 0x[0-9a-f]+ \[[0-9a-f]+/([0-9a-f]+)/")


def symbols(nm: str, elf: str, names: list[str]) -> dict[str, int]:
    out = subprocess.run([nm, elf], capture_output=True, text=True, check=True).stdout
    res = {}
    for line in out.splitlines():
        t = line.split()
        if len(t) == 3 and t[2] in names:
            res[t[2]] = int(t[0], 16) & ~1
    missing = set(names) - set(res)
    if missing:
        raise SystemExit(f"bench_stm32g4: symbols {sorted(missing)} not in {elf}")
    return res


def qemu_counts(elf: str, nm: str) -> dict[int, list[int]]:
    """Instruction counts of every bracket, per phase (99 = calibration)."""
    sym = symbols(nm, elf, ["bench_mark_begin", "bench_mark_end", "bench_phase"])
    begin, end, phase_fn = sym["bench_mark_begin"], sym["bench_mark_end"], sym["bench_phase"]
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-singlestep", "-d", "exec,nochain",
           "-D", "/dev/stderr", "-kernel", elf]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    phases: dict[int, list[int]] = {}
    order = [99, 0, 1, 2, 3]
    current = -1
    counting = False
    count = 0
    prev = -1
    assert proc.stderr is not None
    for line in proc.stderr:
        m = TRACE.match(line)
        if not m:
            continue
        pc = int(m.group(1), 16)
        if pc == phase_fn and prev != phase_fn:
            current += 1
            phases[order[current]] = []
        if pc == begin and prev != begin:
            counting, count = True, 0
        elif pc == end and prev != end and counting:
            phases[order[current]].append(count)
            counting = False
        if counting:
            count += 1
        prev = pc
    out = proc.stdout.read().decode() if proc.stdout else ""
    rc = proc.wait()
    if rc != 0:
        raise SystemExit(f"bench_stm32g4: QEMU run failed ({rc}): {out}")
    return phases


def bench_constants() -> tuple[int, int]:
    src = (Path(__file__).parent / "bench_stm32g4_tick.c").read_text()
    warm = int(re.search(r"#define BENCH_WARM (\d+)u", src).group(1))
    ticks = int(re.search(r"#define BENCH_TICKS (\d+)u", src).group(1))
    return warm, ticks


def host_count(binary: str) -> float:
    """callgrind: drv_fast_isr inclusive Ir per call (all calls of the four runs)."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "cg.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", binary],
                       capture_output=True, text=True, check=True)
        txt = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
                             capture_output=True, text=True, check=True).stdout
    for line in txt.splitlines():
        if re.search(r"[\s:]drv_fast_isr\b", line):
            m = re.match(r"\s*([\d,]+)", line)
            if m:
                warm, ticks = bench_constants()
                return int(m.group(1).replace(",", "")) / (4 * (warm + ticks + 1))
    raise SystemExit("bench_stm32g4: drv_fast_isr not in the callgrind output")


def main() -> int:
    qemu_elf, nm, host_bin, prefix, build = sys.argv[1:6]
    chips = sys.argv[6:]
    ph = qemu_counts(qemu_elf, nm)
    empty = min(ph[99])
    host = host_count(host_bin)
    warm, ticks = bench_constants()
    print("Fast tick per joint (drv_fast_isr), instructions per tick; Cortex-M4F = QEMU mps2-an386 trace count "
          f"of the -Os hard-float build, {ticks} ticks per method after {warm} warm-up ticks, empty bracket "
          f"({empty} instructions) subtracted")
    print(f"{'method':<7} {'M4F mean':>9} {'M4F min':>8} {'M4F max':>8} {'us@170MHz':>10} {'% of 100us':>11} "
          f"{'vs target 400':>14} {'vs M':>6}")
    means = []
    for m, name in METHODS.items():
        c = [x - empty for x in ph[m]]
        mean = sum(c) / len(c)
        means.append(mean)
        print(f"{name:<7} {mean:>9.1f} {min(c):>8} {max(c):>8} {mean / 170.0:>10.2f} {mean / 170.0:>10.2f}% "
              f"{mean / 400.0:>13.2f}x {mean / means[0]:>6.2f}")
    print(f"host x86-64 gcc -O2 (callgrind Ir, drv_fast_isr inclusive, all four methods and warm-up averaged): "
          f"{host:.1f} per tick; Cortex-M4F mean over methods {sum(means) / len(means):.1f} "
          f"= {sum(means) / len(means) / host:.2f}x the host count")
    print()
    print("Image sizes (make firmware), targets: application <= 32 KiB flash and 8 KiB RAM, bootloader <= 8 KiB flash")
    subprocess.run([sys.executable, str(Path(__file__).resolve().parents[2] / "firmware/ports/stm32g4/size_report.py"),
                    prefix, build, *chips], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
