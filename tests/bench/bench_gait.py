"""Benchmark of the walking planner and whole-body controller (issue 6): time of one host cycle
next to the 1 ms budget, plus the walking figures (tracking, ZMP, shove limits).

Run:  .venv/bin/python tests/bench/bench_gait.py        (about 1.5 minutes on 2 cores)
      or `make bench-gait` once the root Makefile includes host/acceldrive/gait/gait.mk
A benchmark, not a test: it prints tables; nothing is asserted.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import sys
import time

import numpy as np

from acceldrive.gait.biped import nominal_posture
from acceldrive.gait.closedloop import GaitLoop, run_walk, shoved_walk, zmp_inside_fraction
from acceldrive.gait.envmode import PitchCompliance, simulate_landing
from acceldrive.gait.recovery import (LateralGait, largest_survivable_impulse_Ns, predicted_impulse_limit_Ns,
                                      simulate_lateral_shove)
from acceldrive.gait.scenarios import spanner_walk
from acceldrive.gait.stepping import ManipulableLimits, StepPlanner
from acceldrive.gait.walker import VspWalker, WalkParams
from acceldrive.gait.wholebody import WholeBodyController

BUDGET_US = 1000.0


def _time(fn, n: int) -> tuple[float, float]:
    for _ in range(50):
        fn()
    samples = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        samples.append((time.perf_counter_ns() - t0) / 1e3)
    samples.sort()
    return statistics.median(samples), samples[int(0.99 * (len(samples) - 1))]


def bench_cycle(n: int = 3000) -> None:
    walker = VspWalker(n_cycles=4)
    ctl = WholeBodyController()
    s = walker.sample(0.3)
    q = ctl.solve_posture(nominal_posture(1.0), s.stance, s.task, None, s.stance_sole_m)
    qd = np.linspace(-0.2, 0.2, 10)
    planner = StepPlanner(0.8, 1.0, ManipulableLimits.from_reach(0.25, 0.6, 38.4, 0.8), 4.0)
    t = [0.0]

    def ref() -> None:
        t[0] = (t[0] + 0.001) % walker.duration_s
        walker.sample(t[0])

    def wbc() -> None:
        ctl.acc_ref(q, qd, s.stance, s.task, None, s.stance_sole_m)

    loop = GaitLoop(walker, ctl)
    q0, qd0 = loop.initial_state(0.0)

    def full() -> None:
        t[0] = (t[0] + 0.001) % walker.duration_s
        loop.cycle(t[0], q0, qd0)

    rows = [
        ("baseline: numpy solve 10x10", lambda: np.linalg.solve(np.eye(10) + 0.1, np.ones(10))),
        ("baseline: forward kinematics", lambda: ctl.model.fk(q, s.stance)),
        ("walker.sample (COG, swing, ZMP ref)", ref),
        ("StepPlanner.decide (2.15 + 2.30, 2.50)", lambda: planner.decide(0.1, -0.3, -0.1, 0.2, 0.0, 0.33)),
        ("WholeBodyController.acc_ref", wbc),
        ("one host cycle: GaitLoop.cycle", full),
    ]
    print("\n== gait: one 1 kHz host cycle, Python/numpy, this machine")
    print(f"{'what':44s} {'median us':>10s} {'p99 us':>10s} {'x baseline':>11s} {'of 1 ms':>8s}")
    base = None
    for name, fn in rows:
        med, p99 = _time(fn, n)
        if base is None:
            base = med
        print(f"{name:44s} {med:10.1f} {p99:10.1f} {med / base:11.1f} {med / BUDGET_US:8.1%}")


def bench_walk() -> None:
    ctl = WholeBodyController()
    t0 = time.perf_counter()
    log = run_walk(VspWalker(n_cycles=20), ctl)
    wall = time.perf_counter() - t0
    sim_s = log.t_s[-1] + 1e-3
    err = np.abs(log.cog_m - log.cog_ref_m).max(axis=0) * 1e3
    log2 = run_walk(VspWalker(n_cycles=3), ctl, acc_gain=0.8, acc_disturbance_rad_s2=np.full(10, 0.5))
    err2 = np.abs(log2.cog_m - log2.cog_ref_m).max(axis=0) * 1e3
    print("\n== gait: VSP walk (Ts = Td = 1.0 s, stride 0.10 m) on double-integrator joints, 1 kHz")
    print(f"{'plant':40s} {'steps':>6s} {'COG err x,y,z mm':>24s} {'swing mm':>9s} {'ZMP in SS':>10s}")
    print(f"{'ideal (DOB-perfect) joints':40s} {20:6d} {np.array2string(err, precision=5):>24s} "
          f"{np.abs(log.task_err[:, 5:8]).max() * 1e3:9.4f} {zmp_inside_fraction(log, ctl.model):10.1%}")
    print(f"{'acc gain 0.8, 0.5 rad/s^2 disturbance':40s} {3:6d} {np.array2string(err2, precision=4):>24s} "
          f"{np.abs(log2.task_err[:, 5:8]).max() * 1e3:9.4f} {zmp_inside_fraction(log2, ctl.model):10.1%}")
    print(f"closed loop wall time {wall:.2f} s for {sim_s:.1f} s walked: real-time factor {sim_s / wall:.2f}")


def bench_shove() -> None:
    g = LateralGait()
    pure = dataclasses.replace(g, min_width_m=-1.0, k_tr_1_s=2.0)
    r = simulate_lateral_shove(g, 2.0)
    print("\n== gait: lateral shove at t = 9.5 s, 38.4 kg, h = 0.8 m (Fig. 2-15)")
    print(f"2 N s: survived {r.survived}, back on the desired sway after {r.steps_to_recover} steps, "
          f"K+U = {r.energy_after_J:.3f} J vs E_max = {r.e_max_J:.3f} J")
    w, nominal, loop, err, _, sat = shoved_walk(WalkParams(t_single_s=0.6, t_double_s=0.2), 1.0, 2.0 / 38.4)
    r_err = [float(np.abs(w.cycles[c].r0_m - w.nominal_start(c)[0]).max()) * 1e3 for c in range(2, 6)]
    print(f"whole-body loop (0.6 s + 0.2 s cycles), 2 N s at 1.0 s: landing foot redirected "
          f"{(w.footholds[3, 0] - nominal[3, 0]) * 1e3:.1f} mm, relative-state error per cycle "
          f"{', '.join(f'{e:.4f}' for e in r_err)} mm, COG tracking {err.max() * 1e3:.4f} mm, saturated {sat}")
    print(f"{'model':52s} {'(2.52) N s':>11s} {'simulated N s':>14s}")
    for name, gg, ms, sw in [("pendulum only, push toward the swing side", pure, True, True),
                             ("pendulum only, push over the support foot", pure, True, False),
                             ("no leg crossing, stepping-point modification", g, True, True),
                             ("no leg crossing, push over the support foot", g, True, False),
                             ("ankle only (ZMP in the sole), fixed footholds", g, False, True)]:
        print(f"{name:52s} {predicted_impulse_limit_Ns(gg):11.2f} "
              f"{largest_survivable_impulse_Ns(gg, modify_steps=ms, toward_swing_side=sw, t_end_s=16.0):14.2f}")


def bench_spanner() -> None:
    sw = spanner_walk()
    ctl = WholeBodyController()
    log = run_walk(sw.walker, ctl, t_start_s=14.0, t_end_s=24.0)
    c, f = sw.cuboid, sw.foot
    print("\n== gait: spanner of Table 2.3 (0.85 m ahead, announced at 8.0 s), 14 s .. 24 s of the walk")
    print(sw.plan.messages[0])
    for leg, name in ((0, "right"), (1, "left")):
        p = log.soles_m[:, leg, :]
        over = ((p[:, 0] + f.left_m > c.x_min_m) & (p[:, 0] - f.right_m < c.x_max_m)
                & (p[:, 1] + f.toe_m > c.y_min_m) & (p[:, 1] - f.heel_m < c.y_max_m))
        print(f"{name} sole over the cuboid for {over.sum() * 1e-3:.3f} s, smallest clearance "
              f"{(p[over, 2] - c.z_max_m).min() * 1e3:.2f} mm above its {c.z_max_m * 1e3:.0f} mm top")
    print(f"COG error max {np.abs(log.cog_m - log.cog_ref_m).max() * 1e3:.5f} mm, references saturated "
          f"{log.saturated} times, ZMP in the polygon {zmp_inside_fraction(log, ctl.model):.1%} of single support")


def bench_landing() -> None:
    print("\n== gait: 2-D foot landing on the unknown 10 degree slope (2.6.3, Tables 2.4-2.5)")
    print(f"{'ankle control':36s} {'peak toe force N':>17s} {'pitch estimate rad':>19s} {'phases':>24s}")
    for name, comp in (("position control (2.71)", None), ("compliance on pitching (2.74-2.75)", PitchCompliance())):
        r = simulate_landing(math.radians(10.0), comp)
        est = "none" if r.pitch_estimate_rad is None else f"{r.pitch_estimate_rad:.4f}"
        print(f"{name:36s} {r.peak_toe_force_N:17.1f} {est:>19s} {'-'.join(e.phase.name for e in r.events):>24s}")


if __name__ == "__main__":
    bench_cycle(int(sys.argv[1]) if len(sys.argv) > 1 else 3000)
    bench_walk()
    bench_shove()
    bench_spanner()
    bench_landing()
