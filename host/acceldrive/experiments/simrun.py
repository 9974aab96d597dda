"""Run a function set on the simulator (acceldrive.sim) in one process, through CAN frames only.

The run is ``acceldrive.drive.simrig.run_lockstep``: the host's start-up (discover, versions,
parameters, enable) in a worker thread while the lockstep simulator moves one host cycle per
SYNC batch, then the host -- ``DriveInterface`` plus ``FunctionSetController`` -- inside the
simulator's thread in the FEEDBACK cycle order: SYNC k at the cycle start, the controller once
SYNC k's feedback reached the host, its references on the bus in the same cycle (no cycle of
latency).  No wall-clock deadline is involved once the drives are enabled, so a run repeats
bit for bit whatever the machine's load; ``JointStates.t_s`` is simulated time since the
drives were enabled and ``JointStates.rx_time_s`` the bus's (the simulator's) time, the clock
the experiments' scripts, faults and external forces are written in.

The robot description is the experiment's (gear ratios, limits, parameters, its joint names in
the report); its joints must be the rig's joints in the rig's order with the same node ids.
The start-up must end within ``startup_margin_s`` of simulated time: the experiments' scripts
start after it (bilateral 0.5 s, grasp 0.4 s), and a drive that is not yet enabled when the
script pushes would spoil the run.  Floating-base rigs are held at their start pose during the
start-up (``run_lockstep``'s hold_base); fixed-base rigs, all the experiments' rigs, are not
touched by that.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acceldrive.drive import DriveError, DriveInterface, RobotDescription
from acceldrive.report import Report

from .runner import FunctionSetController

__all__ = ["SimRun", "run_on_sim"]


@dataclass
class SimRun:
    summary: dict[str, Any]
    sim_trace: dict[str, np.ndarray]
    host_trace: np.ndarray  # rows of FunctionSetController.trace_rows
    drive_interface: DriveInterface
    controller: FunctionSetController
    startup_sim_s: float = 0.0  # simulated time of the start-up (the drives enabled at this simulator time)


def _on_rig(rig, robot: RobotDescription) -> RobotDescription:
    """``robot`` with the rig's joint names (run_lockstep's check) after checking count, order and nodes."""
    mine = [(j.name, j.node) for j in robot.joints]
    theirs = [(j.name, int(j.node)) for j in rig.joints]
    if [n for _, n in mine] != [n for _, n in theirs]:
        raise ValueError(f"robot {robot.name!r} joints (name, node) {mine} are not rig {rig.name!r}'s {theirs} "
                         "(same nodes in the same order)")
    return dataclasses.replace(robot, joints=tuple(dataclasses.replace(j, name=name)
                                                   for j, (name, _) in zip(robot.joints, theirs)))


def run_on_sim(rig_name, controller: FunctionSetController, robot: RobotDescription, n_cycles: int, *,
               startup_margin_s: float = 0.3, fault_policy: str = "stop", report: Path | Report | None = None,
               faults=None) -> SimRun:
    """Start-up and ``n_cycles`` host cycles of ``controller`` against a rig (its name or an acceldrive.sim Rig).

    ``startup_margin_s``: the most simulated time the start-up may take (DriveError beyond it).
    ``faults``: an acceldrive.sim FaultSchedule (simulator time) injected into the run.
    ``report``: an acceldrive.report Report the caller finishes (it may add its own tables first),
    or a folder for a Report written here; either gets the simulator's bus log (logs/sim.blf),
    the controller's tables, plots and trace (``FunctionSetController.fill_report``) and the
    simulator's summary.  A run that fails still fills the report with what the controller saw.
    """
    from acceldrive.drive.simrig import run_lockstep
    from acceldrive.sim.rig import load_rig
    from acceldrive.sim.sim import SimOptions

    rig = load_rig(rig_name) if isinstance(rig_name, str) else rig_name
    if n_cycles < 1:
        raise ValueError(f"n_cycles must be >= 1, got {n_cycles}")
    sim_robot = _on_rig(rig, robot)
    own_report = report is not None and not isinstance(report, Report)
    rep = Report(report, f"{rig.name}: {robot.name} on the simulator", rig=rig.name, rate_hz=robot.rate_hz,
                 cycles=n_cycles) if own_report else report
    record = rep.log_path("sim.blf") if rep is not None else None
    startup_late = {"t_s": None}

    def watch_startup(sim, di) -> bool:  # stop a start-up that outlasts the margin: the script would run on limp drives
        if di.stats.cycles == 0 and sim.t_s > startup_margin_s:
            startup_late["t_s"] = sim.t_s
            return True
        return False

    try:
        run = run_lockstep(rig, controller, n_cycles, robot=sim_robot, faults=faults, fault_policy=fault_policy,
                           options=SimOptions(progress=False, record_path=record), on_chunk=watch_startup)
        if startup_late["t_s"] is not None:
            raise DriveError(f"rig {rig.name!r}: the start-up of robot {robot.name!r} took more than startup_margin_s "
                             f"{startup_margin_s:g} s of simulated time (still running at {startup_late['t_s']:g} s)")
        if run.startup_sim_s > startup_margin_s:
            raise DriveError(f"rig {rig.name!r}: the start-up of robot {robot.name!r} took {run.startup_sim_s:g} s of "
                             f"simulated time, more than startup_margin_s {startup_margin_s:g} s")
    except BaseException as e:
        if rep is not None:
            controller.fill_report(rep, None, {"rig": rig.name}, joint_names=robot.joint_names)
            if own_report:
                rep.finish("error", 1, str(e))
        raise
    if rep is not None:
        controller.fill_report(rep, run.drive_interface, {"simulator": run.summary, "rig": rig.name,
                                                          "startup_sim_s": run.startup_sim_s},
                               joint_names=robot.joint_names)
        if own_report:
            rep.finish("ok", 0, None)
    return SimRun(run.summary, run.trace, np.array(controller.trace_rows), run.drive_interface, controller,
                  run.startup_sim_s)
