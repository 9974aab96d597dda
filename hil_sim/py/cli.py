"""`acceldrive sim`: run a rig as a hardware-in-the-loop server for a separate host process.

    acceldrive sim serve --rig flywheel --link slcan --duration 10
        prints "slcan port: /dev/pts/N"; a host opens it with python-can
        interface="slcan", channel="/dev/pts/N", sleep_after_open=0.1 (as a USB-CAN adapter)
    acceldrive sim serve --rig biped3d --link udp_multicast ...
        ONLY inside a private network namespace (unshare -n; ip link set lo up;
        ip route add 224.0.0.0/4 dev lo): multicast on a normal network leaves the machine
    acceldrive sim run --rig biped3d --duration 2 [--video]
        one process: the minimal host holds the start pose; bus log, plots, summary (and an H.264 mp4)
    acceldrive sim rigs      the rigs shipped and their joints

The simulator owns the clock (lockstep by default, --realtime to pace to the wall
clock), records every frame (--log run.blf | run.log) and writes a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

MULTICAST_GROUP = "239.74.163.2"


def _load_rig_and_faults(args: argparse.Namespace):
    """(rig, fault schedule or None), or None after printing what is wrong with the files."""
    from acceldrive.sim.faults import FaultSchedule
    from acceldrive.sim.rig import RigError, load_rig

    try:
        rig = load_rig(args.rig)
        return rig, (FaultSchedule.from_toml(args.faults) if args.faults else None)
    except RigError as exc:
        print(f"acceldrive sim: {exc}", file=sys.stderr)
        return None


def cmd_serve(args: argparse.Namespace) -> int:
    import pybullet as p

    from acceldrive.sim.hostlink import PythonCanLink, SlcanAdapter
    from acceldrive.sim.sim import SimOptions, Simulator, TimeMode

    loaded = _load_rig_and_faults(args)
    if loaded is None:
        return 2
    rig, faults = loaded
    if args.link == "slcan":
        link = SlcanAdapter()
        print(f"slcan port: {link.port}", flush=True)
    else:
        link = PythonCanLink.udp_multicast(args.group, args.port, fd=True)
        print(f"udp_multicast group: {args.group} port {args.port}", flush=True)
    opts = SimOptions(time_mode=TimeMode.REALTIME if args.realtime else TimeMode.LOCKSTEP,
                      host_timeout_s=args.host_timeout, record_path=args.log, trace=False, progress=args.progress,
                      video_path=args.video)
    client = p.connect(p.DIRECT)
    sim = Simulator(rig, client, link, opts, faults)
    try:
        if args.link == "slcan":
            if not link.wait_open(args.wait_host):  # the host opens the adapter ('O')
                print(f"acceldrive sim: no host opened {link.port} within {args.wait_host} s", file=sys.stderr)
                return 3
        summary = sim.run(args.duration)
        if args.link == "slcan":
            summary["slcan"] = {"bad_lines": link.bad_lines, "frames_from_host": link.frames_from_host,
                                "frames_to_host": link.frames_to_host, "bitrate": link.bitrate,
                                "data_bitrate": link.data_bitrate}
            link.wait_closed(5.0)  # let the host close first ('C')
        if args.summary:
            sim.write_summary(args.summary, {k: v for k, v in summary.items() if k == "slcan"})
        print(json.dumps({k: summary[k] for k in ("sim_time_s", "host_cycles", "host_timeouts", "real_time_factor")}),
              flush=True)
    finally:
        sim.close()
        link.close()
        p.disconnect(client)
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """Run a rig in one process with the minimal host holding the start pose (PD, Table 2.5 gains)."""
    from acceldrive.sim.harness import run_rig
    from acceldrive.sim.plots import time_series
    from acceldrive.sim.sim import SimOptions, TimeMode

    loaded = _load_rig_and_faults(args)
    if loaded is None:
        return 2
    rig, faults = loaded
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    targets = [j.initial_pos_rad for j in rig.joints]

    def hold(t, fb):
        return [args.kp * (q - f.pos_rad) - args.kv * f.vel_rad_s for q, f in zip(targets, fb)]

    video = out / f"{rig.name}.mp4" if args.video else None
    opts = SimOptions(time_mode=TimeMode.REALTIME if args.realtime else TimeMode.LOCKSTEP, trace=True,
                      progress=None if not args.no_progress else False, video_path=video)
    res = run_rig(rig, hold, args.duration, options=opts, faults=faults,
                  record_path=out / f"{rig.name}.{args.log_format}")
    tr = res.trace
    files = [time_series(out / "joints.png", tr["t_s"], {j.name: tr["pos_rad"][:, i] for i, j in enumerate(rig.joints)},
                         "joint position [rad or m]", f"{rig.name}: holding the start pose")]
    if "sensors_N" in tr:
        labels = [f"{s.name}.{lab}" for s in rig.force_sensors for lab in s.labels]
        files.append(time_series(out / "force_sensors.png", tr["t_s"],
                                 {lab: tr["sensors_N"][:, i] for i, lab in enumerate(labels)}, "normal force [N]"))
    (out / "summary.json").write_text(json.dumps(res.summary, indent=2, default=str) + "\n")
    s = res.summary
    print(f"acceldrive sim run: {rig.name} {s['sim_time_s']:g} s in {s['wall_s']} s wall "
          f"(x{s['real_time_factor']} real time), bus load {100 * s['bus']['load']:.1f} %, "
          f"{s['host_timeouts']} host timeouts; wrote {out} ({', '.join(f.name for f in files)}"
          f"{', ' + rig.name + '.mp4' if video else ''})")
    return 0


def cmd_rigs(args: argparse.Namespace) -> int:
    from acceldrive.sim.rig import RIGS_DIR, load_rig

    for path in sorted(RIGS_DIR.glob("*.toml")):
        rig = load_rig(path)
        print(f"{rig.name:<10} {len(rig.joints):>2} joints  {rig.bus.mode.value:<7} {rig.doc}")
        print(f"{'':<10} joints: {', '.join(j.name for j in rig.joints)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sim", help="hardware-in-the-loop simulator: serve a rig to a separate host process",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    s = p.add_subparsers(dest="sim_command", metavar="SIMCMD")
    s.required = True
    sv = s.add_parser("serve", help="run a rig behind an emulated slcan adapter or a udp_multicast bus")
    sv.add_argument("--rig", default="flywheel", help="rig name (hil_sim/rigs) or path to a rig TOML")
    sv.add_argument("--link", choices=("slcan", "udp_multicast"), default="slcan")
    sv.add_argument("--duration", type=float, default=10.0, help="simulated seconds (default 10)")
    sv.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lockstep")
    sv.add_argument("--host-timeout", type=float, default=2.0, help="lockstep wait for a host batch, s")
    sv.add_argument("--wait-host", type=float, default=30.0, help="slcan: wait this long for the host to open")
    sv.add_argument("--log", type=Path, default=None, help="bus log (.blf or candump .log)")
    sv.add_argument("--video", type=Path, default=None, help="H.264 mp4 of the run (25 frames per simulated s)")
    sv.add_argument("--summary", type=Path, default=None, help="JSON run summary")
    sv.add_argument("--faults", type=Path, default=None, help="fault schedule TOML ([[fault]] tables)")
    sv.add_argument("--group", default=MULTICAST_GROUP, help="udp_multicast IPv4 group")
    sv.add_argument("--port", type=int, default=43113, help="udp_multicast port")
    sv.add_argument("--progress", action="store_true", help="progress bar")
    sv.set_defaults(func=cmd_serve)
    rn = s.add_parser("run", help="run a rig in this process, the minimal host holding the start pose")
    rn.add_argument("--rig", default="biped3d", help="rig name (hil_sim/rigs) or path to a rig TOML")
    rn.add_argument("--duration", type=float, default=2.0, help="simulated seconds (default 2)")
    rn.add_argument("--out", type=Path, default=Path("build/sim"), help="output folder (default build/sim)")
    rn.add_argument("--kp", type=float, default=900.0, help="host PD position gain, 1/s^2 (Table 2.5)")
    rn.add_argument("--kv", type=float, default=60.0, help="host PD velocity gain, 1/s (Table 2.5)")
    rn.add_argument("--faults", type=Path, default=None, help="fault schedule TOML ([[fault]] tables)")
    rn.add_argument("--video", action="store_true", help="also write OUT/<rig>.mp4 (H.264, 25 frames per simulated s)")
    rn.add_argument("--realtime", action="store_true", help="pace to the wall clock instead of lockstep")
    rn.add_argument("--log-format", choices=("blf", "log"), default="blf")
    rn.add_argument("--no-progress", action="store_true")
    rn.set_defaults(func=cmd_run)
    rg = s.add_parser("rigs", help="list the shipped rigs")
    rg.set_defaults(func=cmd_rigs)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(prog="acceldrive")
    register(ap.add_subparsers())
    ns = ap.parse_args(["sim", *sys.argv[1:]])
    sys.exit(ns.func(ns))
