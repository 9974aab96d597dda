"""Simulator benchmark (`make bench-sim`, part of `make bench`): tables, not assertions.

1. Real-time factor of the 10-DOF biped (rigs/biped3d) standing for 10 s: 10 drives (firmware core) at
   10 kHz = the physics step, a 1 kHz host (MiniHost, Table 2.5 PD gains) in lockstep over the emulated
   CAN-FD bus; against bare pybullet stepping of the same model in the same process (same URDF, same
   physics settings, the HIL run's joint torques replayed every step: setJointMotorControlArray +
   stepSimulation). Each is run twice, the faster run counts (other processes share the machine).
   Targets (issue 4): >= 1.5x real time, <= 25 % overhead over bare pybullet. Both walls are the stepping
   loops (setup and teardown printed apart).
2. Where the time of one step goes (a separate, instrumented 1 s run).
3. Host-to-drive latency on the emulated bus, 10 joints at 1 kHz, CAN FD 1/5 Mbit/s and classic 1 Mbit/s
   (same rig; classic uses AccRefC8 groups of 3 and FbMotion + FbTorque): frame submit -> end of frame
   (bus), and -> the drive tick that takes it.

4. Measurement-to-actuation delay in the two lockstep cycle orders (sim.CycleOrder BATCH and FEEDBACK).

    .venv/bin/python tests/bench/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pybullet as p

from acceldrive.sim import minihost as mh_mod
from acceldrive.sim import sim as sim_mod
from acceldrive.sim.harness import run_rig
from acceldrive.sim.rig import RIGS_DIR, load_rig
from acceldrive.sim.sim import CycleOrder, SimOptions
from acceldrive.sim.world import PhysicsWorld


def stand_law(rig):
    targets = [j.initial_pos_rad for j in rig.joints]

    def law(t, fb):
        return [900.0 * (q - f.pos_rad) - 60.0 * f.vel_rad_s for q, f in zip(targets, fb)]
    return law


def hil_run(rig, duration_s: float, trace: bool = True):
    """The HIL run; its trace keeps joint states and torques at 1 kHz (for the replay), not drive internals."""
    t0 = time.perf_counter()
    res = run_rig(rig, stand_law(rig), duration_s,
                  options=SimOptions(trace=trace, trace_drives=False, progress=False))
    return time.perf_counter() - t0, res


def bare_run(rig, tau_1khz: np.ndarray, duration_s: float) -> tuple[float, float]:
    """(wall s, trunk height drop m) of bare pybullet stepping with the HIL torques replayed."""
    c = p.connect(p.DIRECT)
    try:
        w = PhysicsWorld(rig, c)
        body, joints = w.body, w.driven
        steps = int(round(duration_s / rig.physics.dt_s))
        per = rig.steps_per_host_cycle
        taus = [row.tolist() for row in tau_1khz]
        z0 = p.getBasePositionAndOrientation(body, physicsClientId=c)[0][2]
        t0 = time.perf_counter()
        for k in range(steps):
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=taus[min(k // per, len(taus) - 1)],
                                        physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        wall = time.perf_counter() - t0
        z1 = p.getBasePositionAndOrientation(body, physicsClientId=c)[0][2]
        return wall, z0 - z1
    finally:
        p.disconnect(c)


def delay_table(rig, duration_s: float) -> list[str]:
    out = [f"  {'cycle order':<12}{'n':>7}{'min us':>9}{'p50 us':>9}{'mean us':>9}{'max us':>9}"
           f"{'refs at deadline':>18}{'missing fb':>12}"]
    for order in (CycleOrder.BATCH, CycleOrder.FEEDBACK):
        res = run_rig(rig, stand_law(rig), duration_s,
                      options=SimOptions(trace=False, trace_drives=False, progress=False, cycle_order=order))
        s = res.summary
        d = s["meas_to_act_us"]
        out.append(f"  {order.value:<12}{d['n']:>7}{d['min']:>9.1f}{d['p50']:>9.1f}{d['mean']:>9.1f}{d['max']:>9.1f}"
                   f"{s['refs_phases_at_deadline']:>18}{s['host']['missing_feedback_cycles']:>12}")
    return out


def breakdown(rig, duration_s: float) -> list[tuple[str, float]]:
    acc: dict[str, float] = {}
    patched = []

    def wrap(cls, name, label):
        orig = getattr(cls, name)

        def w(*a, **k):
            t = time.perf_counter()
            r = orig(*a, **k)
            acc[label] = acc.get(label, 0.0) + time.perf_counter() - t
            return r
        setattr(cls, name, w)
        patched.append((cls, name, orig))

    for cls, name, label in [(sim_mod, "_stepSimulation", "pybullet stepSimulation"),
                             (sim_mod, "_getJointStates", "pybullet getJointStates"),
                             (sim_mod, "_setJointMotorControlArray", "pybullet setJointMotorControlArray"),
                             (sim_mod.Simulator, "_step_c", "== whole physics step"),
                             (sim_mod.Simulator, "_drain", "delivered frames: log, latency, to host (C bus)"),
                             (sim_mod.Simulator, "_record", "trace record (per host cycle)"),
                             (mh_mod.MiniHost, "inline_cycle", "host: Sync (+ refs in BATCH order)"),
                             (mh_mod.MiniHost, "inline_refs", "host: decode 10 FbFd, PD, encode refs"),
                             (sim_mod.Simulator, "_host_cycle", "== host-cycle start (publish, Sync)"),
                             (sim_mod.Simulator, "_refs_phase", "== references phase (publish, refs)")]:
        wrap(cls, name, label)
    try:
        wall, res = hil_run(rig, duration_s, trace=False)
    finally:
        for cls, name, orig in patched:
            setattr(cls, name, orig)
    steps = res.summary["steps"]
    py = sum(acc.get(k, 0.0) for k in ("pybullet stepSimulation", "pybullet getJointStates",
                                       "pybullet setJointMotorControlArray"))
    acc["physics step minus pybullet (one C call: encoder, 10 drives, bus; glue)"] = acc["== whole physics step"] - py
    rows = sorted(((k, v / steps * 1e6) for k, v in acc.items()), key=lambda kv: -kv[1])
    rows.append(("wall per step (instrumented)", wall / steps * 1e6))
    return rows


def classic_rig(name: str):
    src = (RIGS_DIR / f"{name}.toml").read_text()
    src = src.replace('[bus]\nmode = "fd"', '[bus]\nmode = "classic"')
    src = src.replace(f'urdf = "{name}.urdf"', f'urdf = "{RIGS_DIR / (name + ".urdf")}"')
    tmp = Path(tempfile.mkdtemp()) / f"{name}_classic.toml"
    tmp.write_text(src)
    return load_rig(tmp)


def latency_table(label: str, rig, duration_s: float) -> list[str]:
    _, res = hil_run(rig, duration_s, trace=False)
    s = res.summary
    sim = res.sim
    out = [f"{label}: bus load {100 * s['bus']['load']:.1f} %, frames {s['bus']['frames']}, "
           f"dropped (tx queue full) {s['bus']['dropped_tx_queue_full']}, max queue {s['bus']['max_queue_frames']}, "
           f"host cycles without complete feedback {s['host']['missing_feedback_cycles']} of {s['host_cycles']}",
           f"  {'frame (direction)':<24}{'frames':>8}{'min us':>9}{'p50 us':>9}{'p99 us':>9}{'max us':>9}"]
    for name, st in s["latency"].items():
        if name.split(":")[1] in ("Sync", "AccRefC8", "AccRefFd16", "AccRefFd32", "FbFd", "FbMotion", "FbTorque"):
            out.append(f"  {name:<24}{st['frames']:>8}{st['min_us']:>9.1f}{st['p50_us']:>9.1f}{st['p99_us']:>9.1f}"
                       f"{st['max_us']:>9.1f}")
    tick = np.array(sim.tick_latency_ns) * 1e-3
    out.append(f"  {'host -> drive tick':<24}{tick.size:>8}{tick.min():>9.1f}{np.percentile(tick, 50):>9.1f}"
               f"{np.percentile(tick, 99):>9.1f}{tick.max():>9.1f}")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 s runs, one repetition (a smoke run)")
    args = ap.parse_args()
    dur = 2.0 if args.quick else 10.0
    reps = 1 if args.quick else 2
    rig = load_rig("biped3d")
    print(f"bench-sim: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    hil_walls, bare_walls, setup_walls, res = [], [], [], None
    for _ in range(reps):
        w, res = hil_run(rig, dur)
        hil_walls.append(res.summary["wall_s"])  # the stepping loop, as the bare run's wall
        setup_walls.append(w - res.summary["wall_s"])
        tau = res.trace["tau_joint_Nm"]
        bw, drop = bare_run(rig, tau, dur)
        bare_walls.append(bw)
    hil, bare = min(hil_walls), min(bare_walls)
    z = np.array(res.trace["base_pos_m"])[:, 2]
    print(f"\n1. 10-DOF biped standing {dur:g} s, lockstep: 10 drives at 10 kHz, host at 1 kHz, CAN FD 1/5 Mbit/s")
    print(f"   {'run':<44}{'wall s':>9}{'x real time':>13}")
    print(f"   {'HIL (drives + bus + host + pybullet)':<44}{hil:>9.2f}{dur / hil:>13.2f}")
    print(f"   {'bare pybullet (same model, torques replayed)':<44}{bare:>9.2f}{dur / bare:>13.2f}")
    print(f"   overhead over bare pybullet: {100 * (hil / bare - 1):.0f} %  (target <= 25 %); "
          f"real-time factor {dur / hil:.2f} (target >= 1.5)")
    print(f"   all walls: HIL {[round(x, 2) for x in hil_walls]}, bare {[round(x, 2) for x in bare_walls]} "
          f"(stepping loops; HIL setup + teardown besides: {[round(x, 2) for x in setup_walls]} s); "
          f"trunk height change over the HIL run {1000 * (z[-1] - z[0]):+.1f} mm, "
          f"missing-feedback cycles {res.summary['host']['missing_feedback_cycles']}")
    print("\n2. time per physics step (instrumented 1 s run; each wrapper adds ~0.3 us)")
    for k, v in breakdown(rig, 1.0):
        print(f"   {k:<46}{v:>9.1f} us")
    print("\n3. host-to-drive latency, 10 joints at 1 kHz (2 s standing each)")
    for line in latency_table("CAN FD 1 Mbit/s nominal, 5 Mbit/s data", rig, 2.0 if not args.quick else 0.5):
        print("   " + line)
    for line in latency_table("classic CAN 1 Mbit/s", classic_rig("biped3d"), 2.0 if not args.quick else 0.5):
        print("   " + line)
    print("\n4. measurement-to-actuation delay, 10 joints FD (drive tick that takes Sync k -> first drive tick that"
          "\n   takes a reference the host sent after Sync k's complete feedback reached it), 1 s standing each")
    for line in delay_table(rig, 1.0 if not args.quick else 0.3):
        print("   " + line)
    print(f"\nbench-sim: load average {os.getloadavg()[0]:.2f} at end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
