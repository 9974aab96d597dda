"""DriveInterface on the simulator: the robot description of a rig, and a lockstep run through CAN frames only.

    from acceldrive.drive.simrig import robot_from_rig, run_lockstep
    robot = robot_from_rig(load_rig("biped3d"))      # joints, nodes, slots, homing, sensor boards
    run = run_lockstep("biped3d", controller, n_cycles=1000, options=SimOptions(video_path=Path("walk.mp4")))
    run.trace["base_pos_m"], run.stats["sensor_missing"], run.startup_sim_s

``robot_from_rig`` is duck-typed on the rig (acceldrive.sim.rig.Rig): it imports nothing of the
simulator (``run_lockstep`` does, when called).  Per joint: node, reference group and slot, gear ratio,
counts per motor revolution (x4 of the encoder's pulses), and ``home_pos_rad`` = the rig's
``initial_pos_rad`` (the emulated encoders are incremental and count from 0 at power-up, where
the joint stands at its initial angle: that is the host's homing).  Every rig force sensor with
a ``node`` becomes a ``[[sensor]]`` of kind "force" (points = its number of points), the rig's
``[imu]`` one of kind "imu" named "imu".  The rig's drive parameters are already the drives'
(the simulator boots them with those), so by default none are uploaded again
(``upload_params=True`` uploads them all: a longer start-up); the interface always sets the
reference form, group, slot, encoder counts and gear ratio.

``run_lockstep``: the simulator (lockstep, FEEDBACK cycle order, in-process pipe link) steps in the
calling thread; the host is a :class:`DriveInterface` on the pipe's python-can bus, nothing else.

  start-up   ``DriveInterface.start`` (discover, versions, parameters, enable) runs in a worker thread
             with ``lockstep=True``: every wait for an answer closes a batch with a SYNC, so simulated
             time advances one host cycle per round trip with the drives still off.  On biped3d that is
             about 70 cycles (10 drives and 3 sensor boards load the 1 Mbit/s / 8 Mbit/s FD bus to about
             85 % with feedback alone; the parameter requests and answers queue behind it).  A limp biped
             sags in that time, so by default the base is held (``hold_base=True``, a pybullet fixed
             constraint at its start pose: the gantry a real biped hangs in while it powers up) and let go
             in the first cycle after every drive answered Enabled.  ``hold_base=False`` shows the sag.
  the loop   then the host runs inline in the simulator's thread, as the simulator's own MiniHost does
             (acceldrive.sim.sim ``host_step`` / ``host_refs_step``): ``begin_cycle`` sends SYNC k at the
             cycle start, and once the simulator has delivered SYNC k's feedback (or its feedback deadline
             passed) ``end_cycle(poll=True)`` takes what arrived, calls the controller and sends the
             references, which the drives apply in the same cycle.  No wall-clock deadline is involved:
             runs repeat exactly; feedback the simulator's deadline cut off arrives one cycle later and
             is counted late / missing as on a real bus.  The start-up runs on simulated time as well:
             its thread reads only while the simulator is parked between cycles (every batch taken), on
             a clock that is the simulated time of that park, so it takes the same cycles however long
             a cycle takes in wall time (a loaded machine); its discover and reply timeouts are
             simulated seconds, and ``startup_timeout_s`` of wall time bounds a stalled simulator or
             start-up.  From the first cycle on, the host's clock is the simulator's: ``JointStates.t_s``
             is the simulated time since the drives were enabled (0 in the first controller cycle);
             the cycle-time statistics stay wall time.  The controller runs in the simulator's thread, so it may read the simulated world
             for evaluation (never for control).
  between    ``on_chunk(sim, di)`` is called every ``chunk_s`` of simulated time (fall checks, progress);
             it returns True to stop the run early.
"""

from __future__ import annotations

import itertools
import os
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable

import can
import numpy as np

from acceldrive.protocol import PROTOCOL

from .interface import Controller, DriveError, DriveInterface
from .robot import BusSpec, JointSpec, RobotDescription, SensorSpec

__all__ = ["SimDriveRun", "robot_from_rig", "run_lockstep"]

_ids = itertools.count()
_SYNC_ID = PROTOCOL.frame_id("Sync", 0)

BUS = "main"


def robot_from_rig(rig, *, upload_params: bool = False, acc_max_rad_s2: float = 1600.0) -> RobotDescription:
    """RobotDescription of ``rig`` on one bus named "main" (FD when the rig's bus is FD), at the rig's host rate.

    ``acc_max_rad_s2``: the joint-side reference clip of every joint (JointSpec's default)."""
    fd = getattr(rig.bus.mode, "value", rig.bus.mode) == "fd"
    joints = []
    for j in rig.joints:
        gear = float(j.motor.gear_ratio)
        params = {k: float(v) for k, v in j.drive.items()} if upload_params else {}
        joints.append(JointSpec(j.name, int(j.node), BUS, gear, int(j.encoder.counts_per_rev), int(j.ref_group),
                                int(j.ref_slot), acc_max_rad_s2=float(acc_max_rad_s2), params=params,
                                home_pos_rad=float(j.initial_pos_rad)))
    sensors = [SensorSpec(s.name, "force", int(s.node), BUS, len(s.points_m)) for s in rig.force_sensors
               if s.node is not None]
    if rig.imu is not None:
        sensors.append(SensorSpec("imu", "imu", int(rig.imu.node), BUS))
    return RobotDescription(rig.name, tuple(joints), {BUS: BusSpec(BUS, fd)}, 1.0 / rig.host_period_s,
                            sensors=tuple(sensors))


class _SimClock:
    """Simulated time as the host's clock once the drives are enabled (JointStates.t_s, HostTime)."""

    def __init__(self, sim) -> None:
        self.sim = sim

    def now(self) -> float:
        return self.sim.t_s

    def sleep_until(self, t_s: float) -> None:  # the simulator paces the loop
        return None


class _SyncCountingBus(can.BusABC):
    """The host's bus with a count of the SYNCs sent through it (the start-up thread's batches).

    Reads wait until the simulator is parked (waiting for the next batch, every batch sent taken): what a
    read gets is then all the simulator published so far, whatever the wall time a cycle took, and an
    empty read means nothing more comes before the next batch.  ``t_s``: the simulated time of that
    park, the start-up's clock (_ParkClock).  The wall-time guard is the run's start-up timeout."""

    def __init__(self, inner: can.BusABC, guard_s: float) -> None:
        self.inner = inner
        self.syncs = 0
        self.taken = 0  # batches the simulator took
        self.parked = False
        self.inline = False  # the start-up is over: the simulator's own thread reads, between its steps
        self.closed = False
        self.t_s = 0.0
        self.guard_s = guard_s
        self.cond = threading.Condition()
        super().__init__(channel=getattr(inner, "channel_info", "sim"))

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.closed:
            raise can.CanOperationError("the simulator run is over")
        self.inner.send(msg, timeout)
        if msg.arbitration_id == _SYNC_ID:
            with self.cond:
                self.syncs += 1
                self.cond.notify_all()

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """One read, never a wait: BusABC.recv would retry an empty read until ``timeout`` of wall time
        passed (measured: 145,768 reads, 1.3 s of CPU, in biped3d's 73 start-up cycles), but once the
        simulator is parked an empty read is final until the next batch."""
        return self._recv_internal(timeout)[0]

    def _recv_internal(self, timeout: float | None):
        if not self.inline:
            with self.cond:
                if not self.cond.wait_for(lambda: self.closed or (self.parked and self.taken == self.syncs), self.guard_s):
                    raise can.CanOperationError(f"the simulator did not finish its cycle within {self.guard_s:g} s of wall time")
        if self.closed:
            raise can.CanOperationError("the simulator run is over")
        return self.inner.recv(0.0), False

    def close_run(self) -> None:
        """The run is over: a start-up thread still reading or sending gets CanOperationError."""
        with self.cond:
            self.closed = True
            self.cond.notify_all()


class _ParkClock:
    """The start-up's clock: simulated time at the simulator's latest park (frozen while the host works)."""

    def __init__(self, bus: _SyncCountingBus) -> None:
        self.bus = bus

    def now(self) -> float:
        return self.bus.t_s

    def sleep_until(self, t_s: float) -> None:  # nothing to wait for: the simulator moves with the batches
        return None


@dataclass
class SimDriveRun:
    summary: dict[str, Any]  # the simulator's summary
    trace: dict[str, np.ndarray]  # the simulator's per-host-cycle trace (truth: base pose, sensor forces, ...)
    stats: dict[str, Any]  # DriveInterface.stats.report()
    drive_interface: DriveInterface
    startup_cycles: int  # host cycles simulated before the drives were enabled (held base when hold_base)
    startup_sim_s: float
    cycles: int  # controller cycles run
    wall_s: float


def run_lockstep(rig, controller: Controller, n_cycles: int, *, robot: RobotDescription | None = None,
                 options=None, faults=None, hold_base: bool = True, fault_policy: str = "stop",
                 on_chunk: Callable[[Any, DriveInterface], bool | None] | None = None, chunk_s: float = 0.05,
                 setup: Callable[[Any], None] | None = None, startup_timeout_s: float = 20.0) -> SimDriveRun:
    """Start the rig's drives through a DriveInterface and run ``n_cycles`` controller cycles (module docstring).

    ``rig``: a rig name or an acceldrive.sim Rig; ``robot``: default ``robot_from_rig(rig)``; ``options``: an
    acceldrive.sim SimOptions (video_path, record_path, ...; lockstep and the FEEDBACK cycle order are
    required); ``faults``: an acceldrive.sim FaultSchedule; ``setup(sim)``: called once the Simulator exists,
    before the start-up (keep ``sim.world`` for an evaluation inside the controller, add bodies, ...)."""
    import pybullet as pb

    from acceldrive.sim.hostlink import PipeLink
    from acceldrive.sim.rig import load_rig
    from acceldrive.sim.sim import CycleOrder, SimOptions, Simulator, TimeMode

    rig = load_rig(rig) if isinstance(rig, str) else rig
    robot = robot or robot_from_rig(rig)
    opt = options or SimOptions(progress=False)
    if opt.time_mode is not TimeMode.LOCKSTEP or opt.cycle_order is not CycleOrder.FEEDBACK:
        raise DriveError(f"run_lockstep needs SimOptions time_mode LOCKSTEP and cycle_order FEEDBACK, got "
                         f"{opt.time_mode.value} / {opt.cycle_order.value}")
    names = [j.name for j in rig.joints]
    if robot.joint_names != names:
        raise DriveError(f"robot {robot.name!r} joints {robot.joint_names} are not rig {rig.name!r}'s {names}")
    if abs(robot.rate_hz * rig.host_period_s - 1.0) > 1e-9:
        raise DriveError(f"robot {robot.name!r} runs at {robot.rate_hz:g} Hz, rig {rig.name!r} at {1 / rig.host_period_s:g} Hz")
    if n_cycles < 1 or chunk_s <= 0:
        raise DriveError(f"n_cycles must be >= 1 and chunk_s > 0, got {n_cycles}, {chunk_s}")
    client = pb.connect(pb.DIRECT)
    link = PipeLink(f"acceldrive-drive-sim-{os.getpid()}-{next(_ids)}")
    pipe = link.host_bus()
    bus = _SyncCountingBus(pipe, startup_timeout_s)
    sim = None
    try:
        sim = Simulator(rig, client, link, opt, faults)
        if setup is not None:
            setup(sim)
        di = DriveInterface({b: bus for b in robot.buses}, robot, clock=_ParkClock(bus), cycle_order="sync_wait_ref",
                            lockstep=True, fault_policy=fault_policy, reply_timeout_s=1.0)
        hold = None
        if hold_base and not rig.fixed_base:
            pos, orn = pb.getBasePositionAndOrientation(sim.world.body, physicsClientId=client)
            hold = pb.createConstraint(sim.world.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], pos,
                                       childFrameOrientation=orn, physicsClientId=client)
        started = threading.Event()
        errors: list[BaseException] = []
        st = {"inline": False, "cycles": 0, "startup_cycles": 0}

        def startup() -> None:
            try:
                di.start(discover_timeout_s=3.0)
            except BaseException as e:  # noqa: BLE001 - raised in the simulator's thread below
                errors.append(e)
            with bus.cond:
                started.set()
                bus.cond.notify_all()

        def host_step() -> None:
            if st["inline"]:
                di.begin_cycle()
                return
            with bus.cond:  # park: the start-up thread's next batch, or the end of the start-up
                bus.t_s = sim.t_s
                bus.parked = True
                bus.cond.notify_all()
                ok = bus.cond.wait_for(lambda: bus.syncs > bus.taken or started.is_set(), startup_timeout_s)
                bus.parked = False
                if not ok:
                    raise DriveError(f"start-up sent no SYNC batch within {startup_timeout_s:g} s of wall time")
                if bus.syncs > bus.taken:
                    bus.taken += 1  # the simulator takes that batch this cycle
                    return
            if errors:
                raise errors[0]
            if hold is not None:
                pb.removeConstraint(hold, physicsClientId=client)
            st["inline"] = True
            bus.inline = True
            st["startup_cycles"] = sim.host_cycles
            di.set_clock(_SimClock(sim))
            di.replies_after_return = True
            di.begin_cycle()

        def host_refs_step() -> None:
            if st["inline"]:
                di.end_cycle(controller, poll=True)
                st["cycles"] += 1

        sim.host_step = host_step
        sim.host_refs_step = host_refs_step
        th = threading.Thread(target=startup, name="acceldrive-drive-startup", daemon=True)
        t_wall = time.perf_counter()
        th.start()
        period = rig.host_period_s
        chunk = max(1, int(round(chunk_s / period)))
        while st["cycles"] < n_cycles:
            todo = chunk if not st["inline"] else min(chunk, n_cycles - st["cycles"])
            sim.run(todo * period)
            if on_chunk is not None and on_chunk(sim, di):
                break
        wall = time.perf_counter() - t_wall
        bus.close_run()
        th.join(timeout=5.0)
        return SimDriveRun(sim.summary(), sim.trace.arrays(), di.stats.report(), di, st["startup_cycles"],
                           st["startup_cycles"] * period, st["cycles"], wall)
    finally:
        bus.close_run()
        if sim is not None:
            sim.close()
        link.close()
        pipe.shutdown()
        bus.shutdown()
        pb.disconnect(client)
