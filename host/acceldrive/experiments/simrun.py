"""Run a function set on the simulator (acceldrive.sim) in one process, through CAN frames only.

The simulator owns time (lockstep) and runs in the calling thread (pybullet); the host --
``DriveInterface`` plus ``FunctionSetController`` -- runs in a worker thread on its own
python-can ``virtual`` bus, exactly as it would on a real adapter.  The host uses
``cycle_order="sync_ref_wait"``: the batch the lockstep simulator waits for is a SYNC
followed by the references, so references use the feedback of the previous SYNC (one host
cycle of latency, as on the simulator's own MiniHost).  Deadlines are wall-clock and set
long (the simulator may run slower than real time); late/missing counts stay meaningful
because in lockstep nothing arrives while the simulator waits for the host.
"""

from __future__ import annotations

import itertools
import os
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import numpy as np

from acceldrive.drive import DriveInterface, RobotDescription

from .runner import FunctionSetController

__all__ = ["SimRun", "run_on_sim"]

_ids = itertools.count()


@dataclass
class SimRun:
    summary: dict[str, Any]
    sim_trace: dict[str, np.ndarray]
    host_trace: np.ndarray  # rows of FunctionSetController.trace_rows
    drive_interface: DriveInterface
    controller: FunctionSetController


def run_on_sim(rig_name, controller: FunctionSetController, robot: RobotDescription, n_cycles: int, *,
               startup_margin_s: float = 0.3, fault_policy: str = "stop", report: Path | None = None,
               faults=None) -> SimRun:
    """Start-up and ``n_cycles`` host cycles of ``controller`` against a rig (its name or an acceldrive.sim Rig).

    ``faults``: an acceldrive.sim FaultSchedule (simulator time) injected into the run.
    """
    import pybullet as p

    from acceldrive.sim.hostlink import PythonCanLink
    from acceldrive.sim.rig import load_rig
    from acceldrive.sim.sim import SimOptions, Simulator

    rig = load_rig(rig_name) if isinstance(rig_name, str) else rig_name
    rig_name = rig.name
    if len(rig.joints) != len(robot.joints):
        raise ValueError(f"rig {rig_name!r} has {len(rig.joints)} joints, robot {robot.name!r} {len(robot.joints)}")
    period = rig.host_period_s
    if abs(1.0 / robot.rate_hz - period) > 1e-12:
        raise ValueError(f"rig {rig_name!r} runs the host at {1.0 / period:g} Hz, robot {robot.name!r} at {robot.rate_hz:g} Hz")
    channel = f"acceldrive-simrun-{os.getpid()}-{next(_ids)}"
    client = p.connect(p.DIRECT)
    link = PythonCanLink.virtual(channel)
    host_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
    sim = Simulator(rig, client, link, SimOptions(host_timeout_s=2.0, progress=False), faults)
    di = DriveInterface({name: host_bus for name in robot.buses}, robot, cycle_order="sync_ref_wait",
                        fb_deadline_s=0.2, missing_limit=50, fault_policy=fault_policy, reply_timeout_s=1.0)
    errors: list[BaseException] = []
    sim_done = threading.Event()

    def host() -> None:
        try:
            di.start(discover_timeout_s=3.0)
            di.run(controller, n_cycles)
            di.disable(quiet=True)
        except BaseException as e:  # noqa: BLE001 - handed to the caller below
            errors.append(e)
        # keep the lockstep simulator moving to its end without the host-absent timeout
        while not sim_done.is_set():
            di._flush_batch()
            sim_done.wait(0.0005)

    th = threading.Thread(target=host, name="acceldrive-host", daemon=True)
    th.start()
    try:
        summary = sim.run(n_cycles * period + startup_margin_s)
    finally:
        sim_done.set()
        th.join(timeout=30)
        sim_trace = sim.trace.arrays()
        sim.close()
        link.close()
        host_bus.shutdown()
        p.disconnect(client)
    if report is not None:
        controller.write_report(report, di, {"simulator": summary, "rig": rig_name})
    if errors:
        raise errors[0]
    return SimRun(summary, sim_trace, np.array(controller.trace_rows), di, controller)
