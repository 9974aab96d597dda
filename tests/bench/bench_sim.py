"""Simulator benchmark (`make bench-sim`, part of `make bench`): tables, not assertions.

1. Real-time factor of the 10-DOF biped (rigs/biped3d) standing for 10 s: 10 drives (firmware core) at
   10 kHz = the physics step, its 3 sensor boards, a 1 kHz host (MiniHost, Table 2.5 PD gains) in lockstep
   over the emulated CAN-FD bus; against bare pybullet stepping of the same model in the same process (same
   URDF, same physics settings, the HIL run's joint torques of every step replayed: setJointMotorControlArray +
   stepSimulation, so the very same states and contacts), and against that plus getJointStates every step
   (the minimal I/O of any torque-controlled pybullet simulation: what is inherent); the baselines are
   stepped in 0.5 s chunks interleaved with the HIL run, so that the three see the same machine load. An earlier baseline
   replayed the 1 kHz trace's torques (held for 10 steps): a different motion with fewer contact points
   (6.8 against 8.0 on average), which made bare steps cheaper than the HIL's. Each is run twice, the faster run counts. Wall and process CPU
   time of the stepping loops (setup and teardown printed apart); CPU time is the robust figure when other
   processes share the machine (wall time then counts their share too).
   Targets (issue 4): >= 1.5x real time, <= 25 % overhead over bare pybullet (the headline ratio).
2. Where the time of one step goes (a separate, instrumented 1 s run); 2b. stepSimulation's own CPU time
   in the HIL loop and bare, by the step's place in the host cycle.
3. Host-to-drive latency on the emulated bus, 10 joints at 1 kHz, CAN FD (the rig's bit rates) and classic
   1 Mbit/s (same rig; classic uses AccRefC8 groups of 3 and FbMotion + FbTorque): frame submit -> end of
   frame (bus), and -> the drive tick that takes it.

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


def hil_run(rig, duration_s: float, trace: bool = True, capture: list | None = None, on_chunk=None):
    """The HIL run; its trace keeps joint states at 1 kHz, not drive internals. ``capture``: gets the joint
    torques sent to pybullet at every step (for the bare replays: the very same physics). The inline host's
    CPU time (MiniHost.inline_cycle + inline_refs, the controller's side) is summed in
    ``res.summary["host_cpu_s"]``. ``on_chunk(sim)``: called every 0.5 s of simulated time, outside the
    run's wall and CPU accounting (the interleaved bare baselines)."""
    host_cpu = [0.0]
    patched = []
    set_torques = sim_mod._setJointMotorControlArray
    if capture is not None:
        def recording(body, joints, mode, forces, physicsClientId):
            capture.append(forces)
            set_torques(body, joints, mode, forces=forces, physicsClientId=physicsClientId)
        sim_mod._setJointMotorControlArray = recording
    for name in ("inline_cycle", "inline_refs"):
        orig = getattr(mh_mod.MiniHost, name)

        def timed(self, _orig=orig):
            c = time.thread_time()
            _orig(self)
            host_cpu[0] += time.thread_time() - c
        setattr(mh_mod.MiniHost, name, timed)
        patched.append((name, orig))
    t0 = time.perf_counter()
    try:
        res = run_rig(rig, stand_law(rig), duration_s,
                      options=SimOptions(trace=trace, trace_drives=False, progress=False), on_chunk=on_chunk,
                      chunk_s=0.5)
    finally:
        for name, orig in patched:
            setattr(mh_mod.MiniHost, name, orig)
        sim_mod._setJointMotorControlArray = set_torques
    res.summary["host_cpu_s"] = host_cpu[0]
    return time.perf_counter() - t0, res


class BareStepper:
    """Bare pybullet stepping of the same model with the HIL run's torques of every step replayed
    (setJointMotorControlArray + stepSimulation: the very same states, contacts included, as the HIL run),
    advanced in chunks so that it can be interleaved with the HIL run (both then see the same load from
    other processes). ``io``: plus the joint-state read every torque-controlled pybullet simulation needs
    (getJointStates of the driven joints, every step). Wall and process CPU time of its stepping loop."""

    def __init__(self, rig, taus: list[list[float]], io: bool = False) -> None:
        self.c = p.connect(p.DIRECT)
        w = PhysicsWorld(rig, self.c)
        self.body, self.joints, self.taus, self.io = w.body, w.driven, taus, io
        self.k = 0
        self.wall_s = self.cpu_s = 0.0

    def advance(self, upto: int) -> None:
        body, joints, c, io = self.body, self.joints, self.c, self.io
        t0, c0 = time.perf_counter(), time.process_time()
        for tau in self.taus[self.k:upto]:
            if io:
                p.getJointStates(body, joints, physicsClientId=c)
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=tau, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        self.wall_s += time.perf_counter() - t0
        self.cpu_s += time.process_time() - c0
        self.k = max(self.k, min(upto, len(self.taus)))

    def close(self) -> None:
        p.disconnect(self.c)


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
                             (sim_mod.Simulator, "_sensor_tick", "sensor boards: sample, encode, submit (C bus)"),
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


def step_cost(rig, duration_s: float) -> list[str]:
    """stepSimulation's own CPU time per call (thread clock: other processes do not count) inside the HIL loop,
    by the step's place in the host cycle, against bare stepping of the same torques; with the contact count
    and the engine parameters of both worlds, to tell a different state from a colder cache."""
    calls: list[int] = []
    contacts: list[int] = []
    orig = sim_mod._stepSimulation
    params: dict = {}

    def timed(physicsClientId: int) -> None:
        t = time.thread_time_ns()
        orig(physicsClientId=physicsClientId)
        calls.append(time.thread_time_ns() - t)
        if len(calls) % 100 == 0:
            contacts.append(len(p.getContactPoints(physicsClientId=physicsClientId)))
        if not params:
            params.update(p.getPhysicsEngineParameters(physicsClientId=physicsClientId))
    sim_mod._stepSimulation = timed
    taus: list[list[float]] = []
    try:
        hil_run(rig, duration_s, trace=False, capture=taus)
    finally:
        sim_mod._stepSimulation = orig
    hil = np.array(calls) * 1e-3
    c = p.connect(p.DIRECT)
    try:
        w = PhysicsWorld(rig, c)
        bare_params = p.getPhysicsEngineParameters(physicsClientId=c)
        per = rig.steps_per_host_cycle
        bare, bare_contacts = [], []
        for k, tau in enumerate(taus):
            p.setJointMotorControlArray(w.body, w.driven, p.TORQUE_CONTROL, forces=tau, physicsClientId=c)
            t = time.thread_time_ns()
            p.stepSimulation(physicsClientId=c)
            bare.append(time.thread_time_ns() - t)
            if (k + 1) % 100 == 0:
                bare_contacts.append(len(p.getContactPoints(physicsClientId=c)))
    finally:
        p.disconnect(c)
    b = np.array(bare) * 1e-3
    k = np.arange(hil.size) % per
    same = {key: v for key, v in params.items() if bare_params.get(key) != v}
    out = [f"  {'':<30}{'median us':>10}{'mean us':>9}  by step within the host cycle (median us)",
           f"  {'HIL loop':<30}{np.median(hil):>10.1f}{hil.mean():>9.1f}  "
           + " ".join(f"{np.median(hil[k == r]):.1f}" for r in range(per)),
           f"  {'bare stepping':<30}{np.median(b):>10.1f}{b.mean():>9.1f}  "
           + " ".join(f"{np.median(b[k == r]):.1f}" for r in range(per)),
           f"  contact points (every 100 steps): HIL mean {np.mean(contacts):.2f}, bare {np.mean(bare_contacts):.2f}; "
           f"engine parameters that differ: {same or 'none'}"]
    return out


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
    runs: dict[str, list[tuple[float, float]]] = {"hil": [], "bare": [], "io": []}
    # lockstep runs are bit-identical, so one traced run gives the torques every timed (untraced) run applies
    taus: list[list[float]] = []
    _, traced = hil_run(rig, dur, capture=taus)
    z = np.array(traced.trace["base_pos_m"])[:, 2]
    setup_walls, host_cpu, res = [], [], None
    for _ in range(reps):
        # the two baselines step along with the HIL run, 0.5 s of simulated time at a time
        bare_s, io_s = BareStepper(rig, taus), BareStepper(rig, taus, io=True)
        try:
            w, res = hil_run(rig, dur, trace=False,
                             on_chunk=lambda sim: (bare_s.advance(sim.step_index), io_s.advance(sim.step_index)))
        finally:
            bare_s.close()
            io_s.close()
        runs["hil"].append((res.summary["wall_s"], res.summary["cpu_s"]))  # the stepping loop, as the bare runs'
        setup_walls.append(w - res.summary["wall_s"] - bare_s.wall_s - io_s.wall_s)
        host_cpu.append(res.summary["host_cpu_s"])
        runs["bare"].append((bare_s.wall_s, bare_s.cpu_s))
        runs["io"].append((io_s.wall_s, io_s.cpu_s))
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in runs.items()}
    hil, bare, io = best["hil"], best["bare"], best["io"]
    host = min(host_cpu)
    bus = rig.bus
    print(f"\n1. 10-DOF biped standing {dur:g} s, lockstep: 10 drives at 10 kHz, 3 sensor boards, host at 1 kHz, "
          f"CAN FD {bus.nominal_bps / 1e6:g}/{bus.data_bps / 1e6:g} Mbit/s")
    print(f"   {'run':<58}{'wall s':>8}{'x real time':>13}{'CPU s':>8}{'CPU vs bare':>13}")
    for label, (w_, c_) in (("HIL (drives + bus + sensor boards + host + pybullet)", hil),
                            ("bare pybullet (same model, torques replayed)", bare),
                            ("bare + getJointStates (minimal torque-control I/O)", io)):
        print(f"   {label:<58}{w_:>8.2f}{dur / w_:>13.2f}{c_:>8.2f}{c_ / bare[1]:>13.3f}")
    print(f"   {'  of the HIL CPU: the host controller (MiniHost, inline)':<58}{'':>8}{'':>13}{host:>8.2f}"
          f"{host / bare[1]:>13.3f}")
    print(f"   overhead over bare pybullet (headline): CPU {100 * (hil[1] / bare[1] - 1):.0f} %, wall "
          f"{100 * (hil[0] / bare[0] - 1):.0f} %  (target <= 25 %); over bare + minimal I/O: CPU "
          f"{100 * (hil[1] / io[1] - 1):.0f} %; real-time factor {dur / hil[0]:.2f} wall, {dur / hil[1]:.2f} CPU "
          f"(target >= 1.5); without the host controller's share: CPU {100 * ((hil[1] - host) / bare[1] - 1):.0f} %")
    print(f"   all runs (wall, CPU s): {({k: [(round(a, 2), round(b, 2)) for a, b in v] for k, v in runs.items()})} "
          f"(stepping loops, untraced; HIL setup + teardown besides: {[round(x, 2) for x in setup_walls]} s); "
          f"traced run: {traced.summary['cpu_s']:.2f} s CPU; trunk height change {1000 * (z[-1] - z[0]):+.1f} mm, "
          f"missing-feedback cycles {res.summary['host']['missing_feedback_cycles']}")
    print("\n2. time per physics step (instrumented 1 s run; each wrapper adds ~0.3 us)")
    for k, v in breakdown(rig, 1.0):
        print(f"   {k:<46}{v:>9.1f} us")
    print("\n2b. stepSimulation CPU time per call, in the HIL loop and bare (1 s each; step 0 follows the host-cycle "
          "start, the references phase falls in step 7 or 8)")
    for line in step_cost(rig, 1.0):
        print("   " + line)
    print("\n3. host-to-drive latency, 10 joints at 1 kHz (2 s standing each)")
    for line in latency_table(f"CAN FD {bus.nominal_bps / 1e6:g} Mbit/s nominal, {bus.data_bps / 1e6:g} Mbit/s data",
                              rig, 2.0 if not args.quick else 0.5):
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
