"""Running a rig against a host in one process: pybullet client, virtual bus, host thread, lockstep.

    result = run_rig(load_rig("flywheel"), law, duration_s=2.0)

The host (``MiniHost``) runs in its own thread on its own python-can bus: by
default a ``PipeBus`` (hostlink.py: one hand-over per cycle), or
``link="virtual"`` for python-can's virtual interface. Nothing but CAN frames
passes between them.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import can
import numpy as np
import pybullet as p

from acceldrive.sim.bus import BusMode
from acceldrive.sim.faults import FaultSchedule
from acceldrive.sim.hostlink import PipeLink, PythonCanLink
from acceldrive.sim.minihost import ControlLaw, HostJoint, MiniHost, SensorFeedback
from acceldrive.sim.rig import Rig
from acceldrive.sim.sim import CycleOrder, SimOptions, Simulator, TimeMode

_channel_ids = itertools.count()


def host_joints(rig: Rig) -> list[HostJoint]:
    """The rig's joints as the host knows them; encoders are incremental, so the host is told the
    start pose (its homing): the drives count from 0 there."""
    return [HostJoint(j.node, j.ref_group, j.ref_slot, j.motor.gear_ratio, j.encoder.counts_per_rev,
                      j.initial_pos_rad) for j in rig.joints]


def new_channel() -> str:
    return f"acceldrive-sim-{os.getpid()}-{next(_channel_ids)}"


def run_inline_chunks(sim: Simulator, mini: MiniHost, link: PipeLink, host_bus: can.BusABC, client: int,
                      duration_s: float, chunk_s: float, stop: Callable[[], bool] = lambda: False) -> dict[str, Any]:
    """Run ``mini`` inline in the simulator's thread (FEEDBACK cycle order: references after this cycle's
    feedback) for up to ``duration_s`` in chunks of ``chunk_s``, until the host fails or ``stop()``; then close
    the simulator, the link, the host's bus and the pybullet client, and raise the host's error if it had one.
    Returns the simulator's last summary (the walks of acceldrive.gait use it)."""
    mini.inline_cycles = int(round(duration_s / sim.rig.host_period_s)) + 10
    sim.host_step = mini.inline_cycle
    sim.host_refs_step = mini.inline_refs
    summary: dict[str, Any] = {}
    try:
        for _ in range(int(math.ceil(duration_s / chunk_s))):
            summary = sim.run(chunk_s)
            if mini.error is not None or stop():
                break
    finally:
        mini.stop_event.set()
        sim.close()
        link.close()
        host_bus.shutdown()
        p.disconnect(client)
    if mini.error is not None:
        raise mini.error
    return summary


@dataclass
class RunResult:
    summary: dict[str, Any]
    trace: dict[str, np.ndarray]
    host: MiniHost
    sim: Simulator


def run_rig(rig: Rig, law: ControlLaw, duration_s: float, *, options: SimOptions | None = None,
            faults: FaultSchedule | None = None, params: dict[int, dict[str, float]] | None = None,
            record_path: Path | None = None, host_start_s: float = 0.0, client: int | None = None,
            host_silent_after_s: float | None = None, link: str = "pipe", host: str = "inline",
            on_chunk: Callable[[Simulator], None] | None = None, chunk_s: float = 0.04,
            sensors: SensorFeedback | None = None) -> RunResult:
    """Run ``rig`` for ``duration_s`` with a MiniHost applying ``law``; return summary, trace and parts.

    ``host``: "inline" (default) runs the host's cycle in the simulator's thread right after each
    publish (it still only reads and writes its python-can bus); "thread" runs it in its own thread,
    waiting for frames like a separate process would. Both give the same frames.

    ``on_chunk``: called with the simulator every ``chunk_s`` of simulated time (video frames).
    ``sensors``: where the host keeps the sensor boards' decoded frames (minihost.SensorFeedback; a law reads
    it through its closure); default a new one, at ``result.host.sensors``. Its ``expected`` nodes default
    to the rig's boards (the host waits for them with the drives' feedback).
    ``host_silent_after_s``: the host process itself stops sending (no Sync, nothing) at that time;
    the simulator then times out each cycle (reported) and the drives run their safe action.
    """
    own_client = client is None
    if own_client:
        client = p.connect(p.DIRECT)
    opts = options or SimOptions()
    if record_path is not None:
        opts.record_path = record_path
    channel = new_channel()
    if link == "virtual":
        sim_link = PythonCanLink.virtual(channel)
        host_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    elif link == "pipe":
        sim_link = PipeLink(channel)
        host_bus = sim_link.host_bus()
    else:
        raise ValueError(f"link {link!r}: 'pipe' or 'virtual'")
    sim = Simulator(rig, client, sim_link, opts, faults)
    feedback_order = opts.time_mode is TimeMode.LOCKSTEP and opts.cycle_order is CycleOrder.FEEDBACK
    if sensors is None:
        sensors = SensorFeedback()
    if not sensors.expected:
        sensors.expected = tuple(sim.boards.nodes)
    mini = MiniHost(host_bus, host_joints(rig), rig.host_period_s, rig.bus.mode is BusMode.FD, law, params=params,
                    start_s=host_start_s, refs_after_feedback=feedback_order, sensors=sensors)
    n_cycles = int(round(duration_s / rig.host_period_s))
    if host_silent_after_s is not None:
        n_cycles = int(round(host_silent_after_s / rig.host_period_s))
    thread = None
    if host == "inline":
        mini.inline_cycles = n_cycles
        sim.host_step = mini.inline_cycle
        if feedback_order:
            sim.host_refs_step = mini.inline_refs
    elif host == "thread":
        thread = mini.start_thread(n_cycles)
    else:
        raise ValueError(f"host {host!r}: 'inline' or 'thread'")
    try:
        if on_chunk is None:
            summary = sim.run(duration_s)
        else:
            n_chunks = max(1, int(round(duration_s / chunk_s)))
            for _ in range(n_chunks):
                summary = sim.run(duration_s / n_chunks)
                on_chunk(sim)
    finally:
        mini.stop_event.set()
        if thread is not None:
            thread.join(timeout=10)
        sim.close()
        sim_link.close()
        host_bus.shutdown()
        if own_client:
            p.disconnect(client)
    if mini.error is not None:
        raise mini.error
    summary["host"] = {"mode": host, "phase": mini.phase, "run_start_cycle": mini.run_start_cycle,
                       "param_failures": mini.param_failures, "missing_feedback_cycles": mini.missing_feedback,
                       "missing_feedback_at": mini.missing_cycles[:60],
                       "decode_errors": mini.decode_errors, "received": mini.received, "refs_sent": mini.refs_sent}
    return RunResult(summary, sim.trace.arrays(), mini, sim)
