"""Sensor boards on the bus: foot force sensors (SensForce) and a link attitude sensor (SensImu), protocol v1.1.

Every ``[[force_sensor]]`` of a rig with a ``node`` and the optional ``[imu]`` table (node, link) is one board,
one bus node of its own. A board answers every Sync the drives answer with one frame, like the drives'
feedback: the simulator calls ``sample`` at the physics step whose drive tick takes that Sync (the Sync was
delivered during the step before), before that step's ``stepSimulation``, i.e. on the same physical state
whose joint angles become that tick's encoder counts (sim.py, ``_sensor_tick``). The frames are submitted
at that tick's time from the board's own node, so they contend with the drives' feedback (lower ids win:
FbFd 0x140 | node before SensForce 0x160 | node before SensImu 0x180 | node), take their transmission
time, are logged, and are subject to the bus faults like every other frame.

Values (encoded with acceldrive.protocol.fast.FastEncoder: the bytes of acceldrive.protocol's encode, from its DBC):
* SensForce: Force0..3 = the normal force (N) at the sensor's points in the rig's order (world.py shares the
  link's contact forces out to them; heel/toe boards: Force0 = heel, Force1 = toe, Force2..3 = 0). A point
  above 2047.75 N is clipped to it and sets StSaturated. StSensorFault is 0: the emulated board has no
  failing self-check.
* SensImu: Roll, Pitch of the link frame in the world frame, Z-Y-X convention (R = Rz(yaw) Ry(pitch)
  Rx(roll)), and their time derivatives from the link's world angular velocity w:
      roll_rate  = (w_x cos(yaw) + w_y sin(yaw)) / cos(pitch)
      pitch_rate = -w_x sin(yaw) + w_y cos(yaw)
  Angles clipped to +-1.6383 rad and rates to +-20.475 rad/s (the message's range; it has no saturation bit).

``samples`` (when recording): per answered Sync, the unquantised truth sent - what tests and evaluations
compare the host's decoded frames with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import can
import numpy as np
import pybullet as p

from acceldrive.protocol import PROTOCOL
from acceldrive.protocol.fast import FastEncoder
from acceldrive.sim.rig import Rig
from acceldrive.sim.world import PhysicsWorld

FORCE_MAX_N = 2047.75  # SensForce Force0..3 range
ANGLE_MAX_RAD = 1.6383  # SensImu Roll, Pitch
RATE_MAX_RAD_S = 20.475  # SensImu RollRate, PitchRate
_FORCE_FIELDS = ("Force0", "Force1", "Force2", "Force3")


@dataclass
class SensorSample:
    """What the boards measured for one Sync (before quantisation)."""

    sync_counter: int
    t_ns: int  # the physics state at the start of the step at this time
    forces_N: dict[int, list[float]]  # force board node -> its points' forces
    attitude: tuple[float, float, float, float] | None  # roll rad, pitch rad, roll rate, pitch rate rad/s


class SensorBoards:
    """The rig's sensor boards; bus node indices ``first_index ..`` in config order (force boards, then IMU)."""

    def __init__(self, rig: Rig, world: PhysicsWorld, fd_bus: bool, first_index: int, record: bool) -> None:
        self.world = world
        self.fd = fd_bus
        self.first_index = first_index
        # (bus node index, protocol node, world sensor model) of each force board
        self.force = [(first_index + i, s.cfg.node, s) for i, s in
                      enumerate(m for m in world.sensors if m.cfg.node is not None)]
        self._slot = {node: world.sensors.index(model) for _, node, model in self.force}  # in read_sensors()
        self.imu_node = rig.imu.node if rig.imu is not None else None
        self.imu_index = first_index + len(self.force)
        self.imu_link = world.link_id(rig.imu.link) if rig.imu is not None else None
        if self.imu_link == -1:  # base: pybullet gives the inertial frame; the link frame is rotated from it
            inertial_orn = p.getDynamicsInfo(world.body, -1, physicsClientId=world.client)[4]
            self._base_inv = p.invertTransform([0, 0, 0], inertial_orn)[1]
        self.record = record
        self._sync_id = PROTOCOL.frame_id("Sync")
        self._enc_force, self._enc_imu = FastEncoder("SensForce"), FastEncoder("SensImu")
        self._force_ids = {node: PROTOCOL.frame_id("SensForce", node) for _, node, _ in self.force}
        self._imu_id = PROTOCOL.frame_id("SensImu", self.imu_node) if self.imu_node is not None else None
        self.samples: list[SensorSample] = []
        self.saturated_frames = 0

    def __len__(self) -> int:
        return len(self.force) + (self.imu_node is not None)

    @property
    def nodes(self) -> list[int]:
        return [node for _, node, _ in self.force] + ([self.imu_node] if self.imu_node is not None else [])

    def sample(self, sync_data: bytes, t_ns: int) -> list[tuple[int, can.Message]]:
        """The boards' frames answering the Sync with payload ``sync_data``: [(bus node index, frame)]."""
        return [(i, can.Message(arbitration_id=cid, data=data, is_extended_id=False, is_fd=self.fd,
                                bitrate_switch=self.fd)) for i, cid, data in self.sample_raw(sync_data, t_ns)]

    def sample_raw(self, sync_data: bytes, t_ns: int) -> list[tuple[int, int, bytes]]:
        """``sample`` as (bus node index, CAN id, payload), without can.Message objects. The frames are FD
        with bit-rate switch on an FD bus (like the drives' feedback), classic otherwise."""
        counter = int(PROTOCOL.decode(self._sync_id, sync_data).values["SyncCounter"])
        echo = counter & 0xFF
        out = []
        forces: dict[int, list[float]] = {}
        readings = self.world.read_sensors() if self.force else []
        for index, node, model in self.force:
            f = readings[self._slot[node]]
            forces[node] = f
            values = {"SyncEcho": echo, "StSaturated": 0, "StSensorFault": 0}
            for name, v in zip(_FORCE_FIELDS, f + [0.0] * (4 - len(f))):
                if v > FORCE_MAX_N:
                    values["StSaturated"] = 1
                values[name] = min(v, FORCE_MAX_N)
            self.saturated_frames += values["StSaturated"]
            out.append((index, self._force_ids[node], self._enc_force.encode(values)))
        att = None
        if self.imu_node is not None:
            att = self.attitude()
            roll, pitch, droll, dpitch = att
            values = {"Roll": _clip(roll, ANGLE_MAX_RAD), "Pitch": _clip(pitch, ANGLE_MAX_RAD),
                      "RollRate": _clip(droll, RATE_MAX_RAD_S), "PitchRate": _clip(dpitch, RATE_MAX_RAD_S),
                      "SyncEcho": echo}
            out.append((self.imu_index, self._imu_id, self._enc_imu.encode(values)))
        if self.record:
            self.samples.append(SensorSample(counter, t_ns, forces, att))
        return out

    def attitude(self) -> tuple[float, float, float, float]:
        """(roll, pitch, roll rate, pitch rate) of the IMU's link now (Z-Y-X, world frame)."""
        w = self.world
        if self.imu_link == -1:
            _, orn = p.getBasePositionAndOrientation(w.body, physicsClientId=w.client)
            orn = p.multiplyTransforms([0, 0, 0], orn, [0, 0, 0], self._base_inv)[1]
            omega = p.getBaseVelocity(w.body, physicsClientId=w.client)[1]
        else:
            st = p.getLinkState(w.body, self.imu_link, computeLinkVelocity=1, computeForwardKinematics=1,
                                physicsClientId=w.client)
            orn, omega = st[5], st[7]
        roll, pitch, yaw = p.getEulerFromQuaternion(orn)
        cy, sy = math.cos(yaw), math.sin(yaw)
        droll = (omega[0] * cy + omega[1] * sy) / max(math.cos(pitch), 1e-9)
        dpitch = -omega[0] * sy + omega[1] * cy
        return roll, pitch, droll, dpitch

    def truth_arrays(self) -> dict[str, np.ndarray]:
        """``samples`` as arrays: sync_counter, t_s, forces_N (samples x all force points), attitude (samples x 4)."""
        s = self.samples
        out = {"sync_counter": np.array([x.sync_counter for x in s]), "t_s": np.array([x.t_ns * 1e-9 for x in s])}
        if self.force:
            out["forces_N"] = np.array([[v for node in x.forces_N for v in x.forces_N[node]] for x in s])
        if self.imu_node is not None:
            out["attitude"] = np.array([x.attitude for x in s])
        return out


def _clip(v: float, lim: float) -> float:
    return lim if v > lim else -lim if v < -lim else v
