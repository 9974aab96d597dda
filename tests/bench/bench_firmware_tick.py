"""Instructions per fast tick of the drive core on the host, with callgrind
(make bench). Counts drv_fast_step inclusive (encoder extension, velocity
estimator, observers, acceleration control, watchdog, clamp) and drv_fast_isr
(plus the fake port's counter read and current write), per call; repeatable.
Baseline in the same run: the M method (a fixed window, the cheapest)."""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from pathlib import Path

TICKS = 20000
METHODS = {0: "M", 1: "T", 2: "M/T", 3: "S"}


def inclusive_ir(out_file: Path, fn: str) -> tuple[int, int]:
    """(inclusive Ir, calls) of fn from callgrind_annotate --inclusive=yes."""
    txt = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out_file)],
                         capture_output=True, text=True, check=True).stdout
    ir = None
    for line in txt.splitlines():
        if re.search(rf"[\s:]{re.escape(fn)}\b", line) and "*" not in line:
            m = re.match(r"\s*([\d,]+)", line)
            if m:
                ir = int(m.group(1).replace(",", ""))
                break
    if ir is None:
        raise RuntimeError(f"{fn} not in callgrind output")
    return ir, 0


def measure(binary: str, method: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "cg.out"
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", binary, str(method),
                        str(TICKS)], capture_output=True, text=True, check=True)
        res = {}
        for fn in ("drv_fast_step", "drv_fast_isr", "vel_update", "dob_update"):
            ir, _ = inclusive_ir(out, fn)
            res[fn] = ir / TICKS
        return res


def main() -> int:
    binary = sys.argv[1]
    print(f"Fast tick cost on the host (x86-64 gcc -O2, callgrind Ir), {TICKS} ticks, shaft sweeping "
          f"0..3 unit velocities, references at 1 kHz; per tick (vel_update and dob_update averaged "
          f"over all ticks, they run inside drv_fast_step)")
    print(f"{'method':<6} {'drv_fast_step':>14} {'drv_fast_isr':>13} {'vel_update':>11} {'dob_update':>11} "
          f"{'vs M':>6}")
    base = None
    for m, name in METHODS.items():
        r = measure(binary, m)
        base = base or r["drv_fast_step"]
        print(f"{name:<6} {r['drv_fast_step']:>14.1f} {r['drv_fast_isr']:>13.1f} {r['vel_update']:>11.1f} "
              f"{r['dob_update']:>11.1f} {r['drv_fast_step'] / base:>6.2f}")
    print("(the drive-board issue measures the same on the Cortex-M4F; target <= 400 per tick per joint there)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
