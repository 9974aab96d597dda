"""Thesis Table 5.4 reproduced with the firmware's M method (make bench).

theta(t) = 10 sin 3t rad (eq. 5.47), P = 500 counts/rev, T_s = 50 us (the
sample period that matches the table's maximum-error row), error = estimate
after sample i minus the true velocity at sample i; first second skipped
(start-up of the longest window), then two periods of the sinusoid. The table's
MSE row is printed for reference; the target is the maximum-error row (within
5 %) and n_opt = 237 (eq. 5.49). The firmware's own C estimator runs through
acceldrive.drivecore.vel_replay.
"""

from __future__ import annotations

import sys

import numpy as np

from acceldrive.drivecore import VelEstimator, vel_n_opt, vel_replay

TABLE_N = [10, 20, 30, 40, 50, 70, 100, 150, 200, 300, 500, 700, 1000]
TABLE_MSE = [17.90, 5.335, 2.613, 1.552, 1.019, 0.6730, 0.5573, 0.5970, 0.7160, 1.013, 1.681, 2.401, 3.559]
TABLE_MAX = [24.82, 12.37, 8.249, 6.333, 5.103, 3.691, 2.675, 1.954, 1.645, 1.463, 1.599, 1.915, 2.499]
P, TS, AMAX = 500, 50e-6, 90.0


def trajectory(duration_s: float = 1.0 + 2 * 2 * np.pi / 3) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(int(duration_s / TS)) * TS
    theta = 10.0 * np.sin(3.0 * t)
    counts = np.floor(theta * P / (2 * np.pi)).astype(np.int64)
    return counts, 30.0 * np.cos(3.0 * t)


def main() -> int:
    counts, w = trajectory()
    skip = int(1.0 / TS)
    n_opt = vel_n_opt(P, TS, AMAX)
    print("Table 5.4 (M method, theta = 10 sin 3t, P = 500, T_s = 50 us), firmware vel.c")
    print(f"{'n':>6} {'max err':>9} {'table':>8} {'ratio':>7} {'MSE':>9} {'table':>8}  within 5%")
    ok = True
    for n, tmse, tmax in zip(TABLE_N, TABLE_MSE, TABLE_MAX):
        vel, _delay, _ = vel_replay(VelEstimator("m", P, TS, n, AMAX), counts)
        e = vel[skip:].astype(np.float64) - w[skip:]
        emax, mse = float(np.max(np.abs(e))), float(np.mean(e * e))
        good = abs(emax / tmax - 1.0) <= 0.05
        ok &= good
        print(f"{n:>6} {emax:>9.3f} {tmax:>8.3f} {emax / tmax:>7.3f} {mse:>9.4f} {tmse:>8.4f}  {'yes' if good else 'NO'}")
    print(f"n_opt (eq. 5.49, firmware) = {n_opt} (thesis: 237) {'ok' if n_opt == 237 else 'MISMATCH'}")
    return 0 if ok and n_opt == 237 else 1


if __name__ == "__main__":
    sys.exit(main())
