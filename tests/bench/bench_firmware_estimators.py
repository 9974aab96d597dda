"""Velocity estimators of the firmware compared (make bench): S, M, M/T and T.

Drive defaults: P = 2000 counts/rev (x4), T_s = 100 us, so the unit velocity
w_u = 2 pi / (P T_s) = 31.4 rad/s (one count per sample); A_max = 100 rad/s^2
gives n_opt = 57 (eq. 5.49) for the compulsory measurement of S, T and M/T.
The encoder is ideal (counts = floor(position)) except where a scenario says.

Per scenario and method: maximum, RMS and mean error against the true velocity
at each sample (after 0.2 s), and the effective delay: the mean information age
of the estimate, half its averaging window plus the time it has been held (the
firmware reports it with every estimate). "S" is the drive's default S-method
(vel_s_min_window_samples = 32: windows of whole alteration intervals, at least
32 samples, closed at every alteration), "S pure" eq. 5.36 alone (windows of one
alteration interval). "M @S n" is the M method with the window whose delay
(n/2 samples) equals that S-method's mean delay in the scenario: the comparison
at equal delay the issue asks for. Targets:
  - RMS(M @S delay) / RMS(S) >= 2 averaged over the constant and slowly
    accelerating speeds (0.05 .. 5 w_u);
  - at standstill under micro-oscillation, RMS(M @n_opt) / RMS(S) >= 10,
    printed against the true velocity, with the upper limit any estimator that
    reads the mean motion exactly can reach there (the oscillation's own
    sub-count velocity is then its whole error), and against the mean motion
    (the oscillation taken as motion to be ignored, the thesis's view in 5.7.1:
    a non-uniform scale gives the same counts, and "average velocity between
    alternate pulses is 0").
The seed's sinusoid (Table 5.4 case) is reported without a target.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from acceldrive.drivecore import VelEstimator, vel_n_opt, vel_replay

P, TS, AMAX = 2000, 100e-6, 100.0
WU = 2 * np.pi / (P * TS)
N_OPT = vel_n_opt(P, TS, AMAX)
SETTLE_S = 0.2
RNG = np.random.default_rng(20261212)


@dataclass
class Scenario:
    name: str
    group: str          # "const", "slow", "ramp", "osc0", "oscM", "scale", "seed"
    pos_counts: np.ndarray  # continuous position in counts at each sample
    vel_rad_s: np.ndarray   # true velocity
    p: int = P
    ts: float = TS
    amax: float = AMAX
    edges: np.ndarray | None = None  # non-uniform scale: count k starts at edges[k % len] + k*len


def counts_of(sc: Scenario) -> np.ndarray:
    x = sc.pos_counts
    if sc.edges is None:
        return np.floor(x).astype(np.int64)
    per = len(sc.edges)
    rev = np.floor(x / per)
    frac = x - rev * per  # 0..per
    k = np.searchsorted(sc.edges, frac, side="right") - 1
    return (rev * per + k).astype(np.int64)


def const(v_units: float, dur_s: float = 1.2, group: str = "const") -> Scenario:
    t = np.arange(int(dur_s / TS)) * TS
    ph = RNG.uniform(0, 1)
    x = v_units * t / TS + ph
    return Scenario(f"const {v_units:g} w_u", group, x, np.full_like(t, v_units * WU))


def accel(v0_units: float, a_rad_s2: float, dur_s: float, group: str) -> Scenario:
    t = np.arange(int(dur_s / TS)) * TS
    v = v0_units * WU + a_rad_s2 * t
    x = (v0_units * WU * t + 0.5 * a_rad_s2 * t * t) * P / (2 * np.pi) + RNG.uniform(0, 1)
    name = f"{'ramp' if group == 'ramp' else 'accel'} {v0_units:g}->{v[-1] / WU:.2f} w_u"
    return Scenario(name, group, x, v)


def oscillation(v_units: float, amp_counts: float, dur_s: float = 1.2) -> Scenario:
    """Shaft micro-oscillation: smooth random jitter (Gaussian-smoothed noise, about
    15 Hz bandwidth) of amp_counts RMS around a count edge (standstill) or on top of
    a multiple of unit velocity; its own velocity is part of the truth."""
    n = int(dur_s / TS)
    t = np.arange(n) * TS
    k = np.exp(-0.5 * (np.arange(-400, 401) / 100.0) ** 2)
    white = RNG.standard_normal(n + len(k) - 1)
    jitter = np.convolve(white, k, mode="valid")[:n]
    jitter *= amp_counts / np.std(jitter)
    x = 1000.0 + v_units * t / TS + jitter  # standstill exactly at a count edge
    v = v_units * WU + np.gradient(jitter, TS) * 2 * np.pi / P
    grp = "osc0" if v_units == 0 else "oscM"
    return Scenario(f"micro-osc {amp_counts:g} ct @ {v_units:g} w_u", grp, x, v)


def oscillation_sine(amp_counts: float, f_hz: float, dur_s: float = 1.2) -> Scenario:
    """Sinusoidal micro-oscillation of amp_counts around a count edge at standstill."""
    t = np.arange(int(dur_s / TS)) * TS
    x = 1000.0 + amp_counts * np.sin(2 * np.pi * f_hz * t)
    v = amp_counts * 2 * np.pi * f_hz * np.cos(2 * np.pi * f_hz * t) * 2 * np.pi / P
    return Scenario(f"micro-osc sine {amp_counts:g} ct {f_hz:g} Hz @ 0", "osc0", x, v)


def scale(v_units: float, spread: float = 0.2) -> Scenario:
    sc = const(v_units, group="scale")
    edges = np.arange(P) + RNG.uniform(-spread, spread, P)
    edges[0] = 0.0
    sc.edges = np.sort(edges)
    sc.name = f"scale +-{spread:g} ct @ {v_units:g} w_u"
    return sc


def seed_sinusoid() -> Scenario:
    ts = 50e-6
    t = np.arange(int((1.0 + 4 * np.pi / 3) / ts)) * ts
    return Scenario("seed 10 sin 3t (P 500, 50 us)", "seed", 10 * np.sin(3 * t) * 500 / (2 * np.pi),
                    30 * np.cos(3 * t), p=500, ts=ts, amax=90.0)


def run(sc: Scenario, est: VelEstimator) -> tuple[float, float, float, float]:
    """(max |error|, RMS error, mean delay s, mean error) after SETTLE_S."""
    vel, delay, _ = vel_replay(est, counts_of(sc))
    skip = int(SETTLE_S / sc.ts)
    e = vel[skip:].astype(np.float64) - sc.vel_rad_s[skip:]
    return (float(np.max(np.abs(e))), float(np.sqrt(np.mean(e * e))), float(np.mean(delay[skip:])),
            float(np.mean(e)))


S_MIN = VelEstimator().s_min_window  # the drive's default (vel_s_min_window_samples)


def main() -> int:
    # speeds off simple fractions of w_u by 0.137 % (a rational speed repeats its count
    # pattern with a short period, where S and T are exact and the comparison would flatter them)
    scenarios = [const(v * 1.00137) for v in (0.05, 0.1, 0.23, 0.37, 0.5, 0.77, 1.3, 1.9, 2.6, 3.4, 4.3, 4.97)]
    scenarios += [accel(v0, 5.0, 1.2, "slow") for v0 in (0.05, 0.4, 1.1, 2.3, 3.6, 4.6)]
    scenarios += [accel(0.5, 50.0, 2.0, "ramp"), accel(3.5, -50.0, 2.0, "ramp")]
    scenarios += [oscillation(0.0, a) for a in (0.1, 0.3)] + [oscillation_sine(0.2, f) for f in (2.0, 10.0)]
    scenarios += [oscillation(v, 0.3) for v in (1.0, 2.0)]
    scenarios += [scale(v) for v in (0.3, 1.5, 2.7)]
    scenarios.append(seed_sinusoid())

    print(f"Firmware velocity estimators: P = {P} counts/rev, T_s = {TS * 1e6:.0f} us, w_u = {WU:.2f} rad/s, "
          f"A_max = {AMAX:g} rad/s^2 -> n_opt = {N_OPT}; errors in rad/s, delay in ms; "
          f"S = drive default (s_min_window {S_MIN}), S pure = eq. 5.36 (s_min_window 1)")
    hdr = f"{'scenario':<34} {'method':<15} {'max':>8} {'rms':>8} {'mean':>8} {'delay':>7}"
    print(hdr)
    print("-" * len(hdr))
    acc: dict[str, list] = {"eq": [], "eq_pure": [], "osc_truth": [], "osc_mean": [], "osc_ideal": [],
                            "osc_truth_pure": [], "bias": [], "bias_pure": []}
    for sc in scenarios:
        n_opt = vel_n_opt(sc.p, sc.ts, sc.amax)
        s = run(sc, VelEstimator("s", sc.p, sc.ts, 1, sc.amax, s_min_window=S_MIN))
        sp = run(sc, VelEstimator("s", sc.p, sc.ts, 1, sc.amax, s_min_window=1))
        n_eq = max(1, min(1024, int(round(2 * s[2] / sc.ts))))
        n_eqp = max(1, min(1024, int(round(2 * sp[2] / sc.ts))))
        m_opt = run(sc, VelEstimator("m", sc.p, sc.ts, min(n_opt, 1024), sc.amax))
        m_eq = run(sc, VelEstimator("m", sc.p, sc.ts, n_eq, sc.amax))
        m_eqp = run(sc, VelEstimator("m", sc.p, sc.ts, n_eqp, sc.amax))
        rows = [("S", s), ("S pure", sp), ("T", run(sc, VelEstimator("t", sc.p, sc.ts, 1, sc.amax))),
                ("M/T n=10", run(sc, VelEstimator("mt", sc.p, sc.ts, 10, sc.amax))),
                ("M n=10", run(sc, VelEstimator("m", sc.p, sc.ts, 10, sc.amax))),
                (f"M n_opt={n_opt}", m_opt), (f"M @S n={n_eq}", m_eq), (f"M @Spure n={n_eqp}", m_eqp)]
        for k, (name, (emax, erms, dly, emean)) in enumerate(rows):
            print(f"{sc.name if k == 0 else '':<34} {name:<15} {emax:>8.4f} {erms:>8.4f} {emean:>+8.4f} "
                  f"{dly * 1e3:>7.2f}")
        r_eq = m_eq[1] / max(s[1], 1e-12)
        r_eqp = m_eqp[1] / max(sp[1], 1e-12)
        r_opt = m_opt[1] / max(s[1], 1e-12)
        truth = float(np.sqrt(np.mean((sc.vel_rad_s - np.mean(sc.vel_rad_s)) ** 2)))
        extra = f"   (RMS of the true velocity's variation {truth:.4f})" if sc.group.startswith("osc") else ""
        print(f"{'':<34} {'ratio M/S':<15} @equal delay {r_eq:6.2f}   @n_opt {r_opt:6.2f}   "
              f"S pure @equal delay {r_eqp:6.2f}{extra}")
        if sc.group in ("const", "slow"):
            acc["eq"].append((m_eq[1], s[1]))
            acc["eq_pure"].append((m_eqp[1], sp[1]))
        if sc.group == "const":
            acc["bias"].append(abs(s[3]))
            acc["bias_pure"].append(abs(sp[3]))
        if sc.group == "osc0":
            acc["osc_truth"].append((m_opt[1], s[1]))
            acc["osc_truth_pure"].append((m_opt[1], sp[1]))
            # an estimator reading exactly the mean motion (what cancellation aims at):
            # its error against the true velocity is the oscillation's own velocity
            acc["osc_ideal"].append((m_opt[1], truth))
            # the thesis's view (5.7.1): the oscillation (or a non-uniform scale, which gives
            # the same counts) is to be ignored, the shaft's motion is its mean
            mean_sc = Scenario(sc.name, sc.group, sc.pos_counts, np.full_like(sc.vel_rad_s, np.mean(sc.vel_rad_s)))
            s_m = run(mean_sc, VelEstimator("s", sc.p, sc.ts, 1, sc.amax, s_min_window=S_MIN))[1]
            m_m = run(mean_sc, VelEstimator("m", sc.p, sc.ts, min(n_opt, 1024), sc.amax))[1]
            acc["osc_mean"].append((m_m, s_m))
    print()
    for key, label in (("eq", f"S (s_min_window {S_MIN}, default)"), ("eq_pure", "S pure (s_min_window 1)")):
        m_mean = float(np.mean([m for m, _ in acc[key]]))
        s_mean = float(np.mean([x for _, x in acc[key]]))
        ratio = m_mean / s_mean
        gm = float(np.exp(np.mean(np.log([m / max(x, 1e-12) for m, x in acc[key]]))))
        print(f"constant and slowly accelerating speeds ({len(acc[key])} scenarios, 0.05 .. 5 w_u), at equal "
              f"delay, {label}:")
        print(f"  mean RMS: M {m_mean:.4f} rad/s, S {s_mean:.4f} rad/s, ratio {ratio:.2f} (target >= 2): "
              f"{'met' if ratio >= 2 else 'NOT met'}; geometric mean of per-scenario ratios {gm:.2f}")
    print(f"constant speeds, |mean error| of the held output (bias): S {np.mean(acc['bias']):.4f} rad/s "
          f"(max {max(acc['bias']):.4f}), S pure {np.mean(acc['bias_pure']):.4f} (max {max(acc['bias_pure']):.4f})")
    rt = [m / max(x, 1e-12) for m, x in acc["osc_truth"]]
    rtp = [m / max(x, 1e-12) for m, x in acc["osc_truth_pure"]]
    ri = [m / max(x, 1e-12) for m, x in acc["osc_ideal"]]
    rm = [m / max(x, 1e-12) for m, x in acc["osc_mean"]]
    print("standstill micro-oscillation, RMS(M @n_opt) / RMS(S):")
    print(f"  against the true velocity: S {', '.join(f'{r:.1f}' for r in rt)}; S pure "
          f"{', '.join(f'{r:.1f}' for r in rtp)} (target >= 10): {'met' if min(rt) >= 10 else 'NOT met'}")
    print(f"  upper limit against the true velocity for an estimator that reads the mean motion exactly "
          f"(the oscillation's sub-count velocity is its whole error): {', '.join(f'{r:.1f}' for r in ri)}")
    print("  against the mean motion (the oscillation ignored, as 5.7.1 intends): "
          + ", ".join(f"{m:.4f}/{x:.4f} = {m / max(x, 1e-12):.0f}" for m, x in acc["osc_mean"])
          + f" (target >= 10): {'met' if min(rm) >= 10 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
