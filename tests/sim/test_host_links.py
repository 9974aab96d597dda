"""Host connections other than the in-process virtual bus: an emulated slcan adapter for a separate
process, and python-can udp_multicast inside a network namespace this test makes itself."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
import time

import can
import pytest

from acceldrive.sim.harness import host_joints
from acceldrive.sim.hostlink import SlcanAdapter
from acceldrive.sim.minihost import MiniHost
from acceldrive.sim.rig import load_rig


def test_slcan_adapter_answers_commands_and_carries_frames_both_ways():
    adapter = SlcanAdapter()
    bus = can.Bus(interface="slcan", channel=adapter.port, sleep_after_open=0.1, bitrate=1_000_000)
    try:
        for _ in range(20):
            adapter.receive(0.01)
        assert adapter.is_open and adapter.bitrate == 1_000_000
        bus.send(can.Message(arbitration_id=0x123, data=b"\x01\x02\x03", is_extended_id=False))
        bus.send(can.Message(arbitration_id=0x040, data=bytes(range(16)), is_extended_id=False, is_fd=True,
                             bitrate_switch=True))
        got = [adapter.receive(1.0), adapter.receive(1.0)]
        assert [(m.arbitration_id, bytes(m.data), m.is_fd) for m in got] == [
            (0x123, b"\x01\x02\x03", False), (0x040, bytes(range(16)), True)]
        adapter.publish([can.Message(arbitration_id=0x141, data=bytes(range(16)), is_fd=True, bitrate_switch=True,
                                     is_extended_id=False)])
        back = bus.recv(2.0)
        assert back is not None and back.arbitration_id == 0x141 and bytes(back.data) == bytes(range(16))
    finally:
        bus.shutdown()  # the client closes before the adapter (NOTES.md)
        adapter.close()


def test_separate_host_process_runs_the_flywheel_through_the_emulated_slcan_adapter(tmp_path):
    summary = tmp_path / "summary.json"
    sim = subprocess.Popen([sys.executable, "-m", "acceldrive.sim.cli", "serve", "--rig", "flywheel", "--link",
                            "slcan", "--duration", "0.3", "--summary", str(summary), "--log", str(tmp_path / "x.blf")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    port = None
    deadline = time.monotonic() + 30
    while port is None and time.monotonic() < deadline:
        line = sim.stdout.readline()
        if line.startswith("slcan port:"):
            port = line.split(":", 1)[1].strip()
    assert port, sim.stderr.read()
    rig = load_rig("flywheel")
    bus = can.Bus(interface="slcan", channel=port, sleep_after_open=0.1, bitrate=1_000_000)
    try:
        host = MiniHost(bus, host_joints(rig), 1e-3, True, lambda t, fb: [10.0])
        host.run(300)
    finally:
        bus.shutdown()
    out, err = sim.communicate(timeout=60)
    assert sim.returncode == 0, err
    s = json.loads(summary.read_text())
    assert s["host_timeouts"] == 0 and s["host_cycles"] == 300
    assert s["slcan"]["bad_lines"] == 0 and s["slcan"]["frames_from_host"] == host.refs_sent + 300 + 1
    # 10 rad/s^2 for about 0.3 s from rest: the drive reports about 3 rad/s
    assert host.fb[0].vel_rad_s == pytest.approx(3.0, abs=0.6), (host.received, s["drives"][0])
    assert s["drives"][0]["cnt_ref_ok"] > 290


UDP_SCRIPT = textwrap.dedent("""
    import json, sys, threading, can, pybullet as p
    from acceldrive.sim.harness import host_joints
    from acceldrive.sim.hostlink import PythonCanLink
    from acceldrive.sim.minihost import MiniHost
    from acceldrive.sim.rig import load_rig
    from acceldrive.sim.sim import SimOptions, Simulator
    rig = load_rig("flywheel")
    link = PythonCanLink.udp_multicast("239.74.163.2", 43117)
    host_bus = can.Bus(interface="udp_multicast", channel="239.74.163.2", port=43117, fd=True)
    c = p.connect(p.DIRECT)
    sim = Simulator(rig, c, link, SimOptions(trace=False))
    host = MiniHost(host_bus, host_joints(rig), 1e-3, True, lambda t, fb: [10.0], filter_own=True,
                    refs_after_feedback=True)
    th = host.start_thread(200)
    s = sim.run(0.2)
    th.join(10)
    host_bus.shutdown(); link.close()
    print(json.dumps({"timeouts": s["host_timeouts"], "ref_ok": s["drives"][0]["cnt_ref_ok"],
                      "vel": host.fb[0].vel_rad_s, "echoes": link.echoes_dropped, "published": s["frames_to_host"]}))
""")


def _namespace_usable() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip not installed"
    r = subprocess.run(["unshare", "-n", "sh", "-c", "ip link set lo up && ip route add 224.0.0.0/4 dev lo"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        return f"cannot make a private network namespace here: {r.stderr.strip() or r.returncode}"
    return None


def test_udp_multicast_link_inside_a_private_network_namespace():
    why = _namespace_usable()
    if why:
        pytest.skip(why)  # never fall back to the real network
    r = subprocess.run(["unshare", "-n", "sh", "-c",
                        f"ip link set lo up && ip route add 224.0.0.0/4 dev lo && exec {sys.executable} -c \"$0\"",
                        UDP_SCRIPT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout.strip().splitlines()[-1])
    assert res["timeouts"] == 0
    assert res["ref_ok"] > 190
    # every frame the simulator sent came back to it and was dropped; the echo of the last hand-over (the
    # references phase may fall on the run's last step) can still be in flight when the link closes
    assert res["published"] - 1 <= res["echoes"] <= res["published"] and res["published"] > 190
    assert res["vel"] == pytest.approx(2.0, abs=0.5)  # 10 rad/s^2 for 0.2 s


def test_virtual_bus_and_threaded_host_give_the_same_frames_as_the_pipe(tmp_path):
    """python-can virtual with the host in its own thread, against the default pipe with the host inline."""
    from acceldrive.sim.harness import run_rig

    rig = load_rig("flywheel")
    frames = []
    for link, host in (("virtual", "thread"), ("pipe", "inline")):
        log = tmp_path / f"{link}.blf"
        res = run_rig(rig, lambda t, fb: [20.0 * (5.0 - fb[0].vel_rad_s)], 0.2, record_path=log, link=link, host=host)
        assert res.summary["host_timeouts"] == 0
        frames.append([(m.timestamp, m.arbitration_id, bytes(m.data)) for m in can.LogReader(str(log))])
    assert len(frames[0]) > 400 and frames[0] == frames[1]
