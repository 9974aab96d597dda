"""Benchmark (not a test): one host cycle of the function-based framework, against the 1 kHz budget.

Rows (median / 99th percentile / max over N cycles, microseconds):
  * baseline: the bare linear algebra of one 18-joint cycle (inverse of an 18x18 fT_r and
    one matrix-vector product), measured in the same process;
  * the four-robot conveying set (4.18, constant layers, cached inverse);
  * the 18-joint parallel-link set of 4.7 (pose-dependent Jacobian: fT_r rebuilt and
    inverted every cycle), Step 2;
  * the same with a position limit active on a real motor (one extra inverse for its release test);
  * frames of one 18-joint cycle through acceldrive.protocol: 18 FbFd decoded, the
    reference group frame built (AccRefFd64, 18 of 31 slots), SYNC built;
  * the sum: framework + frames, next to the 1000 us budget of a 1 kHz host.
Run: python tests/bench/bench_host.py [--cycles N]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from acceldrive.experiments.decentralized import conveying_set
from acceldrive.experiments.parallel_link import DEFAULT_POSE, parallel_link_set
from acceldrive.functions import PositionLimit
from acceldrive.protocol import PROTOCOL

DT = 1e-3


def _time(fn, n: int) -> np.ndarray:
    for _ in range(min(50, n)):
        fn()
    out = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        fn()
        out[k] = time.perf_counter() - t0
    return out * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=3000)
    n = ap.parse_args().cycles
    rng = np.random.default_rng(1)
    rows = []

    m = rng.normal(size=(18, 18)) + 6 * np.eye(18)
    u = rng.normal(size=18)
    rows.append(("baseline: inv(18x18) + matvec", _time(lambda: np.linalg.inv(m) @ u, n)))

    fs4 = conveying_set()
    z4 = np.zeros(4)
    k4 = [0]

    def cyc4():
        k4[0] += 1
        fs4.step(z4 + 1e-4 * k4[0], z4, z4, k4[0] * DT, DT)

    rows.append(("conveying set, 4 joints (4.18)", _time(cyc4, n)))

    fs = parallel_link_set(2)
    q = DEFAULT_POSE.copy()
    v = np.zeros(18)
    f = np.zeros(18)
    k18 = [0]

    def cyc18(fset=fs):
        k18[0] += 1
        fset.step(q + 1e-5 * np.sin(k18[0] * 0.01), v, f, k18[0] * DT, DT)

    t18 = _time(cyc18, n)
    rows.append(("parallel link, 18 joints, Step 2 (4.7)", t18))

    # with one position limit active on real motor 1 (4.34): it replaced a task row (4.6.5) and its
    # release test solves the configuration it would return to, every cycle
    e = np.zeros(18)
    e[0] = 1.0
    pl = PositionLimit("PL_r1", e, priority=0, x_max=float(q[0]) - 0.01, stiffness=600.0, damping=70.0, mass=1.0)
    fsl = parallel_link_set(2, extra=[pl])
    kk = [0]

    def cyc18l():
        kk[0] += 1
        fsl.step(q, v, f, kk[0] * DT, DT)

    t18l = _time(cyc18l, n)
    rows.append((f"parallel link + position limit on motor 1 ({fsl.activity()['PL_r1']})", t18l))

    fb = [PROTOCOL.to_message("FbFd", {"PosCounts": 1000 * i, "MotorVel": 0.5, "SyncEcho": 7, "MotorTauDis": 0.01}, i + 1)
          for i in range(18)]
    acc = rng.normal(size=18) * 10

    def frames():
        for msg in fb:
            PROTOCOL.decode_frame(msg)
        PROTOCOL.make_accref(0, acc, 3, form="AccRefFd64")
        PROTOCOL.make_sync(7, 123456, fd_bus=True)

    tfr = _time(frames, max(200, n // 5))
    rows.append(("frames: 18 FbFd decode + AccRefFd64 + SYNC", tfr))

    base = np.median(rows[0][1])
    print(f"\nhost cycle of the function-based framework ({n} cycles, this machine, CPython)\n")
    print(f"{'what':52s} {'median us':>10s} {'p99 us':>9s} {'max us':>9s} {'x baseline':>11s} {'of 1 kHz budget':>16s} {'> 1000 us':>10s}")
    for name, t in rows:
        med = np.median(t)
        print(f"{name:52s} {med:10.1f} {np.percentile(t, 99):9.1f} {t.max():9.1f} {med / base:11.1f} {med / 1000.0:15.1%}"
              f" {np.mean(t > 1000.0):10.2%}")
    total = np.median(t18) + np.median(tfr)
    total99 = np.percentile(t18, 99) + np.percentile(tfr, 99)
    print(f"{'18-joint cycle: framework + frames':52s} {total:10.1f} {total99:9.1f} {'':9s} {total / base:11.1f} {total / 1000.0:15.1%}")
    try:
        load = " (load average %.2f when the run ended: p99 and max include preemption by other processes)" % os.getloadavg()[0]
    except OSError:
        load = ""
    print(f"\n1 kHz budget: 1000 us; the 18-joint host cycle uses {total:.0f} us median, {total99:.0f} us at the 99th percentile"
          f" (bus transfer time not included; see `acceldrive protocol busload`){load}.")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
