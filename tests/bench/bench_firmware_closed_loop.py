"""Acceleration control in a closed loop with each velocity estimator (make bench).

The thesis's flywheel (Table 5.1: J = 0.003 kg m^2, K_t = 60.3 mNm/A, 500 ppr =
2000 x4 counts/rev) driven by the firmware (host library) at a 10 kHz fast tick;
a 1 kHz host velocity loop a_ref = k_v (w_cmd - w_fb) with k_v = 20 1/s on the
drive's own velocity estimate (as in 5.9.1: w_cmd ramps 0 -> 40 rad/s in 5 s
and holds; a 0.2 N.m load for 0.5 s at t = 7 s). G_v = G_dis = G swept.

Columns: velocity error RMS (true velocity against w_cmd, t = 1..9 s except the
disturbance; dominated by the ramp's tracking lag 8/k_v = 0.4 rad/s), the hold
offset (mean velocity error while holding 40 rad/s, t = 5.5..6.9 s: an
estimator's bias shows here), peak error during the disturbance, current noise (RMS of the
current minus its 10 ms moving mean, the "sound noise" of 5.9.1), and the
disturbance estimate's noise while holding speed (t = 5.5..6.9 s).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from acceldrive.drivecore import DriveBank
from acceldrive.protocol import PROTOCOL
from acceldrive.protocol.params import PARAMS

J, KT, CPR, DT = 0.003, 0.0603, 2000, 100e-6
KV = 20.0
DUR_S = 9.0


def run(method: int, window: int, g: float, s_min: int) -> tuple[float, float, float, float, float]:
    bank = DriveBank(1)
    bank.set_param(0, "vel_method", method)
    bank.set_param(0, "vel_window_samples", window)
    bank.set_param(0, "vel_s_min_window_samples", s_min)
    bank.set_param(0, "dob_cutoff_rad_s", g)
    bank.set_param(0, "vel_filter_cutoff_rad_s", g)
    bank.set_param(0, "reac_cutoff_rad_s", g)
    bank.set_param(0, "max_acc_rad_s2", 100.0)
    bank.set_param(0, "watchdog_timeout_us", 20000)
    enc = np.zeros(1, dtype=np.int32)
    bank.step(enc)
    bank.rx_all(PROTOCOL.make_command(1, "Enable"))
    theta = w = 0.0
    counter = 0
    n = int(DUR_S / DT)
    w_true = np.empty(n)
    w_cmd = np.empty(n)
    cur = np.empty(n)
    tau = np.empty(n // 10)
    for k in range(n):
        t = k * DT
        wc = 40.0 * min(t / 5.0, 1.0)
        if k % 10 == 0:
            st = bank.status(0)
            tau[k // 10] = st.tau_dis_Nm
            aref = KV * (wc - st.vel_rad_s)
            msg, _ = PROTOCOL.make_accref(0, [max(-1638.0, min(1638.0, aref))], counter, form="AccRefFd16")
            counter = (counter + 1) % 15
            bank.rx_all(msg)
            bank.tx()
        enc[0] = math.floor(theta * CPR / (2 * math.pi))
        i = float(bank.step(enc)[0])
        tau_l = 0.2 if 7.0 <= t < 7.5 else 0.0
        a = (KT * i - tau_l) / J
        theta += w * DT + 0.5 * a * DT * DT
        w += a * DT
        w_true[k], w_cmd[k], cur[k] = w, wc, i
    t = np.arange(n) * DT
    err = w_true - w_cmd
    steady = (t >= 1.0) & ((t < 7.0) | (t >= 8.0))
    dist = (t >= 7.0) & (t < 8.0)
    mov = np.convolve(cur, np.ones(100) / 100, mode="same")
    hold = (t >= 5.5) & (t < 6.9)
    th = np.arange(len(tau)) * 10 * DT
    return (float(np.sqrt(np.mean(err[steady] ** 2))), float(np.mean(err[hold])), float(np.max(np.abs(err[dist]))),
            float(np.sqrt(np.mean((cur - mov)[hold] ** 2))), float(np.std(tau[(th >= 5.5) & (th < 6.9)])))


S_MIN = int(PARAMS["vel_s_min_window_samples"].default)
G_DEFAULT = float(PARAMS["dob_cutoff_rad_s"].default)
TAU_NOISE_MAX_NM = 0.0075  # the criterion the default cutoffs were chosen by (params.toml)


def main() -> int:
    print("Closed loop (thesis 5.9.1 analogue): flywheel, 2000 counts/rev, 10 kHz tick, 1 kHz velocity loop "
          "k_v = 20 1/s, 0.2 N.m disturbance; G_dis = G_v = G_reac = G")
    print(f"{'estimator':<16} {'G rad/s':>8} {'vel err rms':>12} {'hold offset':>12} {'dist peak':>10} "
          f"{'cur noise A':>12} {'tau^ std N.m':>13}")
    configs = [("M n=10", 0, 10, 1), ("M n=57 (n_opt)", 0, 57, 1), ("S pure", 3, 10, 1),
               (f"S s_min={S_MIN}", 3, 10, S_MIN)]
    best: dict[str, float] = {}
    for g in (50.0, 100.0, 200.0, 250.0, 300.0, 500.0):
        for name, method, window, s_min in configs:
            e, off, pk, cn, ts = run(method, window, g, s_min)
            print(f"{name:<16} {g:>8.0f} {e:>12.4f} {off:>+12.4f} {pk:>10.3f} {cn:>12.4f} {ts:>13.5f}")
            if ts <= TAU_NOISE_MAX_NM:
                best[name] = max(best.get(name, 0.0), g)
    print(f"largest G with tau^ noise <= {TAU_NOISE_MAX_NM} N.m: "
          + ", ".join(f"{n} {best.get(n, 0.0):.0f}" for n, *_ in configs)
          + f" rad/s (drive default G = {G_DEFAULT:.0f} rad/s, S s_min = {S_MIN})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
