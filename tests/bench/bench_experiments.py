"""Benchmark (not a test): the seed's bilateral stages (Table 3.3) and two-arm grasp (4.5.4) on the simulator.

Bilateral rows, one closed-loop run each over CAN frames (acceldrive.experiments.sim_bilateral.run_stage),
at host rates 1 and 2 kHz: touching motion against the slave-side post (impact speed, |x_m - x_s|
at contact and in contact, |f_m + f_s| in contact), the free motion's apparent mass and Coulomb
friction of the pair and the manipulation force of a 0.1 rad, 1 Hz reciprocation, stage 5's
position limit; plus stage 4 with K_f = 0.5 (the contact-stable gain on a 1-2 kHz host).
Ratios against stage 2 at the same rate (the baseline measured in this process) follow.
Grasp rows (acceldrive.experiments.sim_grasp.run_grasp): the 4.5.4 sequence at 1 and 2 kHz with
the host-rate force gain k_f = 0.5 and with Table 4.4's 1.5.
Run: python tests/bench/bench_experiments.py [--stages 1,2,3,4,5] [--rates 1000,2000] [--no-grasp]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

from acceldrive.experiments.bilateral import TABLE_3_2
from acceldrive.experiments.sim_bilateral import run_stage, table
from acceldrive.experiments.sim_grasp import DEFAULT_SCRIPT, run_grasp


def _bilateral(stages: list[int], rates: list[float]) -> None:
    rows, cpu = [], []
    for hz in rates:
        runs = [(s, TABLE_3_2) for s in stages] + ([(4, dataclasses.replace(TABLE_3_2, k_f=0.5))] if 4 in stages else [])
        for s, p in runs:
            c0 = time.process_time()
            rows.append(run_stage(s, 1.0 / hz, p=p))
            cpu.append(time.process_time() - c0)
    print(f"bilateral stages on the simulator (load average {os.getloadavg()[0]:.1f}, 2 cores), CPU per run "
          + ", ".join(f"{c:.1f}" for c in cpu) + " s")
    print(table(rows))
    for hz in rates:
        same = [r for r in rows if abs(1 / r.period_s - hz) < 1e-6]
        base = next((r for r in same if r.stage == 2), None)
        if base is not None:
            print(f"{hz:.0f} Hz: manipulation force / stage 2's: "
                  + ", ".join(f"stage {r.stage} (K_f {r.k_f:g}) {r.f_manip_Nm / base.f_manip_Nm:.2f}" for r in same if r.stage in (1, 3, 4)))


def _grasp(rates: list[float]) -> None:
    print("\ntwo-arm grasp task shift (4.5.4) on the twoarm rig")
    print("| host Hz | k_f | f_cmd (N.m) | f_1-f_2 held / moving (N.m) | std moving (N.m) | contact min pinch / from grasp (N) "
          "| load moved (mrad) | T phases | CPU (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for hz in rates:
        for k_f in (DEFAULT_SCRIPT.k_f, 1.5):
            c0 = time.process_time()
            r = run_grasp(dataclasses.replace(DEFAULT_SCRIPT, k_f=k_f), period_s=1.0 / hz)
            cpu = time.process_time() - c0
            f = r.figures()
            phases = " -> ".join("+".join(p[0]) for p in r.phases())
            print(f"| {hz:.0f} | {k_f:g} | {f['grasp_cmd_Nm']:.2f} | {f['internal_held_mean_Nm']:.3f} / {f['internal_moving_mean_Nm']:.3f} | "
                  f"{f['internal_moving_std_Nm']:.3f} | {f['contact_min_pinch_N']:.2f} / {f['contact_min_N']:.2f} | "
                  f"{1e3 * f['load_sum_ptp_rad']:.0f} | {phases} | {cpu:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stages", default="1,2,3,4,5")
    ap.add_argument("--rates", default="1000,2000", help="host rates in Hz")
    ap.add_argument("--no-grasp", action="store_true")
    a = ap.parse_args()
    rates = [float(r) for r in a.rates.split(",")]
    _bilateral([int(s) for s in a.stages.split(",")], rates)
    if not a.no_grasp:
        _grasp(rates)


if __name__ == "__main__":
    main()
