"""Benchmark: `acceldrive log inspect` against python-can reading + cantools decoding.

A 1-minute log of 12 joints at 1 kHz is synthesised (classic CAN: 4 buses of
3 joints, about 1.9 M frames; CAN FD: one bus, about 0.85 M frames), written
with python-can's writers, then read back twice in this one process:
  baseline  python-can LogReader, each frame decoded with cantools
            (Message.decode of the message its id maps to, looked up once per id);
  fast      acceldrive.tools: read_log (numpy readers) + FastDecoder + the whole
            inspect analysis.
The decoded values of both are checked identical, signal by signal (exit 1 if not).
Prints a table with times, frame rates and the speed-up.

    .venv/bin/python tests/bench/bench_log.py [--seconds 60] [--formats blf,log]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import can
import numpy as np

from acceldrive.tools.decode import FastDecoder
from acceldrive.tools.inspect import analyse
from acceldrive.tools.logread import read_log
from acceldrive.tools.synthlog import SynthSpec, synth_robot, write_log


def baseline(path: str, dec: FastDecoder):
    """python-can + cantools; returns {message: {signal: list}} and times."""
    by_id = {}
    for plan in dec.plans:
        if plan.node_bits:
            for node in range(1 << plan.node_bits):
                by_id[plan.frame_id | node] = (plan.name, plan.cantools_msg)
        else:
            by_id[plan.frame_id] = (plan.name, plan.cantools_msg)
    out: dict = {}
    c0 = time.process_time()
    t0 = time.perf_counter()
    msgs = list(can.LogReader(path))
    t1 = time.perf_counter()
    for m in msgs:
        hit = by_id.get(m.arbitration_id)
        if hit is None or m.is_error_frame or m.is_remote_frame:
            continue
        name, cm = hit
        vals = cm.decode(m.data, decode_choices=False)
        cols = out.get(name)
        if cols is None:
            cols = out[name] = {k: [] for k in vals}
        for k, v in vals.items():
            cols[k].append(v)
    t2 = time.perf_counter()
    return out, len(msgs), t1 - t0, t2 - t1, time.process_time() - c0


def fast(path: str, dec: FastDecoder):
    c0 = time.process_time()
    t0 = time.perf_counter()
    res = read_log(path)
    t1 = time.perf_counter()
    d = dec.decode(res.frames)
    t2 = time.perf_counter()
    rep = analyse(res.frames, d, dec)
    t3 = time.perf_counter()
    return res, d, rep, t1 - t0, t2 - t1, t3 - t2, time.process_time() - c0


def compare(base: dict, d) -> tuple[int, int]:
    """(values compared, mismatches)."""
    n = bad = 0
    for name, cols in base.items():
        dm = d.messages.get(name)
        if dm is None:
            return n, bad + sum(len(v) for v in cols.values())
        order = np.argsort(dm.rows, kind="stable")
        for sig, vals in cols.items():
            ref = np.asarray(vals)
            got = dm.signals[sig][order]
            n += len(ref)
            if len(ref) != len(got):
                bad += abs(len(ref) - len(got)) or 1
                continue
            bad += int(np.count_nonzero(ref != got))
    return n, bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--formats", default="blf,log", help="file suffixes to bench")
    ap.add_argument("--fd", default="both", choices=("classic", "fd", "both"))
    args = ap.parse_args()
    dec = FastDecoder.from_files()
    rows = []
    failed = False
    buses = {"classic": [False], "fd": [True], "both": [False, True]}[args.fd]
    with tempfile.TemporaryDirectory() as tmp:
        for fd in buses:
            table = synth_robot(SynthSpec(joints=12, duration_s=args.seconds, fd=fd), dec)
            for fmt in args.formats.split(","):
                path = os.path.join(tmp, f"robot_{'fd' if fd else 'classic'}.{fmt}")
                t0 = time.perf_counter()
                write_log(table, path)
                t_write = time.perf_counter() - t0
                base, nb, b_read, b_dec, b_cpu = baseline(path, dec)
                res, d, rep, f_read, f_dec, f_an, f_cpu = fast(path, dec)
                n, bad = compare(base, d)
                failed |= bad > 0 or nb != len(res.frames)
                rows.append((f"{'FD' if fd else 'classic'} .{fmt}", len(res.frames), os.path.getsize(path),
                             b_read, b_dec, f_read, f_dec, f_an, n, bad, b_cpu, f_cpu))
                print(f"  [{rows[-1][0]}] written in {t_write:.1f} s; inspect verdict: "
                      f"{rep['verdict']['missed_deadlines']} missed deadlines", file=sys.stderr)
    print(f"log inspection, {args.seconds:g} s of 12 joints at 1 kHz (same files, same process)")
    hdr = (f"{'log':<14}{'frames':>10}{'MB':>7}{'pycan read s':>13}{'cantools s':>11}{'base total s':>13}"
           f"{'fast read s':>12}{'decode s':>9}{'analyse s':>10}{'fast total s':>13}{'speed-up':>9}{'read x':>8}"
           f"{'values':>11}{'diff':>6}{'cpu base s':>11}{'cpu fast s':>11}{'cpu x':>7}")
    print(hdr)
    for (name, nf, size, br, bd, fr, fdc, fa, n, bad, bc, fc) in rows:
        bt, ft = br + bd, fr + fdc + fa
        print(f"{name:<14}{nf:>10}{size / 1e6:>7.1f}{br:>13.2f}{bd:>11.2f}{bt:>13.2f}{fr:>12.3f}{fdc:>9.3f}{fa:>10.3f}"
              f"{ft:>13.3f}{bt / ft:>8.1f}x{br / fr:>7.1f}x{n:>11}{bad:>6}{bc:>11.2f}{fc:>11.2f}{bc / fc:>6.1f}x")
    print("rates: " + "; ".join(f"{r[0]}: python-can {r[1] / r[3] / 1e3:.0f}k frames/s, numpy reader "
                                f"{r[1] / r[5] / 1e6:.2f}M frames/s" for r in rows))
    print("fast total = read + decode + the whole inspect analysis; base total = read + decode only;")
    print("wall seconds (perf_counter) and CPU seconds of this process (process_time: less sensitive to other load)")
    if failed:
        print("MISMATCH between the fast path and python-can + cantools", file=sys.stderr)
        return 1
    print("decoded values identical to python-can + cantools")
    return 0


if __name__ == "__main__":
    sys.exit(main())
