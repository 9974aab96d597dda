"""Benchmark: the DriveInterface on the simulated biped3d (acceldrive.drive.simrig.run_lockstep).

Prints, for the 10-drive biped standing 1 s under one joint PD law (400 1/s^2, 40 1/s):
  * start-up: host cycles simulated before every drive is enabled, and the trunk's sag, with the
    base held during start-up (the default) and without;
  * host cost: CPU seconds per run for acceldrive.sim's MiniHost and for the DriveInterface, the same
    law, the same simulator, measured in this process (ratio against MiniHost), and the
    DriveInterface's wall time per host cycle.
CPU time (time.process_time) rather than wall time: the machine is shared.

    .venv/bin/python tests/bench/bench_drive_sim.py [--repeat N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from acceldrive.drive.simrig import run_lockstep
from acceldrive.sim.harness import run_rig
from acceldrive.sim.rig import load_rig
from acceldrive.sim.sim import SimOptions

KP_1_S2, KV_1_S = 400.0, 40.0
N_CYCLES = 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs of each host (default 2)")
    args = ap.parse_args()
    rig = load_rig("biped3d")
    q0 = np.array([j.initial_pos_rad for j in rig.joints])

    def pd(st):
        return KP_1_S2 * (q0 - st.pos_rad) - KV_1_S * st.vel_rad_s

    def law(t_s, fb):
        q = np.array([f.pos_rad for f in fb])
        qd = np.array([f.vel_rad_s for f in fb])
        return list(KP_1_S2 * (q0 - q) - KV_1_S * qd)

    print(f"biped3d, {N_CYCLES} controller cycles at 1 kHz, joint PD {KP_1_S2:g} 1/s^2, {KV_1_S:g} 1/s")
    print()
    print("| start-up | cycles before enable | trunk z start [m] | z min [m] | sag [mm] |")
    print("|---|---|---|---|---|")
    last = None
    for hold in (True, False):
        r = run_lockstep(rig, pd, N_CYCLES, hold_base=hold)
        z = r.trace["base_pos_m"][:, 2]
        print(f"| {'base held (default)' if hold else 'base free'} | {r.startup_cycles} | {z[0]:.4f} | {z.min():.4f} "
              f"| {1e3 * (z[0] - z.min()):.1f} |")
        last = r
    print()
    cpu_mini, cpu_di = [], []
    for _ in range(args.repeat):
        c = time.process_time()
        run_rig(rig, law, (N_CYCLES + last.startup_cycles) * rig.host_period_s, options=SimOptions(progress=False))
        cpu_mini.append(time.process_time() - c)
        c = time.process_time()
        r = run_lockstep(rig, pd, N_CYCLES)
        cpu_di.append(time.process_time() - c)
    sim_s = (N_CYCLES + last.startup_cycles) * rig.host_period_s
    print(f"| host ({sim_s:.3f} s simulated, best of {args.repeat}) | CPU [s] | ratio to MiniHost |")
    print("|---|---|---|")
    print(f"| acceldrive.sim MiniHost (inline) | {min(cpu_mini):.2f} | 1.00 |")
    print(f"| DriveInterface, run_lockstep (inline after start-up) | {min(cpu_di):.2f} | {min(cpu_di) / min(cpu_mini):.2f} |")
    print()
    print(f"DriveInterface host cycle (wall, both halves): mean {r.stats['cycle_time_mean_us']:.0f} us, "
          f"max {r.stats['cycle_time_max_us']:.0f} us; late {r.stats['late']}, missing {r.stats['missing']}, "
          f"sensor missing {r.stats['sensor_missing']} of {N_CYCLES} cycles")


if __name__ == "__main__":
    main()
