"""The rig in pybullet: one client passed in, joints found by URDF name, every parameter set.

What ``PhysicsWorld`` does with a pybullet client (DIRECT mode, created by the
caller) - each line a pitfall of shared/NOTES.md:

* ``resetSimulation`` then every physics parameter set explicitly
  (``fixedTimeStep``, ``numSubSteps=0``, ``numSolverIterations``, ERP, gravity):
  ``numSubSteps`` and others survive a reset.
* URDF loaded with ``URDF_USE_INERTIA_FROM_FILE`` (otherwise pybullet replaces
  link inertias); self-collision on for rigs whose links touch each other.
* Every joint's default velocity motor is switched off (force 0), joint and link
  damping set to 0 (pybullet's default joint damping is 0.04), and
  ``maxJointVelocity`` raised (default cap 100 rad/s).
* Driven joints: torques sent with ``TORQUE_CONTROL`` every step (they last one
  step). Passive joints (sliders of the 2-D biped, the loads' rail joints) get
  nothing.
* Rotor and gear inertia reflected to the joint (gear^2 J, motor.py) are added to
  the child link's inertia about the joint axis (revolute) or to its mass
  (prismatic: a linear axis on a horizontal rail; gear in rad/m).

Force sensors: contact points of the sensor's link (normal force and position
from ``getContactPoints``) are shared out to the sensor points as a rigid plate
on load cells shares a load: two points (heel, toe) linearly along their line,
four points (sole corners) bilinearly over their rectangle; a contact outside
the span goes to the nearest point(s) (weights clipped to 0..1). Forces in N.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from acceldrive.sim.rig import ForceSensorConfig, Rig, RigError


class PhysicsWorld:
    def __init__(self, rig: Rig, client: int) -> None:
        self.rig = rig
        self.client = client
        c = client
        ph = rig.physics
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=ph.dt_s, numSubSteps=0, numSolverIterations=ph.solver_iterations,
                                    erp=ph.contact_erp, contactERP=ph.contact_erp, frictionERP=ph.contact_erp,
                                    enableConeFriction=1, deterministicOverlappingPairs=1, physicsClientId=c)
        p.setGravity(*ph.gravity_m_s2, physicsClientId=c)
        p.setTimeStep(ph.dt_s, physicsClientId=c)
        self.terrain_ids = self._build_terrain()
        flags = p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_SELF_COLLISION | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT
        orn = p.getQuaternionFromEuler(rig.base_rpy_rad)
        try:
            self.body = p.loadURDF(str(rig.urdf_path), rig.base_position_m, orn, useFixedBase=rig.fixed_base,
                                   flags=flags, physicsClientId=c)
        except p.error as exc:
            raise RigError(f"{rig.urdf_path}: pybullet could not load it ({exc})") from None
        n = p.getNumJoints(self.body, physicsClientId=c)
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {p.getBodyInfo(self.body, physicsClientId=c)[0].decode(): -1}
        for j in range(n):
            info = p.getJointInfo(self.body, j, physicsClientId=c)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        for link in range(-1, n):
            p.changeDynamics(self.body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                             lateralFriction=ph.friction, maxJointVelocity=ph.max_joint_velocity_rad_s,
                             physicsClientId=c)
        all_joints = list(range(n))
        p.setJointMotorControlArray(self.body, all_joints, p.VELOCITY_CONTROL, forces=[0.0] * n, physicsClientId=c)
        self.driven = [self.joint_index[j.name] for j in rig.joints]
        self.joint_types = [p.getJointInfo(self.body, k, physicsClientId=c)[2] for k in self.driven]
        for jc, k, jtype in zip(rig.joints, self.driven, self.joint_types):
            refl = jc.motor.reflected_inertia_kgm2
            if refl <= 0:
                continue
            dyn = p.getDynamicsInfo(self.body, k, physicsClientId=c)
            mass, inertia = dyn[0], list(dyn[2])
            if jtype == p.JOINT_PRISMATIC:
                p.changeDynamics(self.body, k, mass=mass + refl, physicsClientId=c)
            else:
                axis = p.getJointInfo(self.body, k, physicsClientId=c)[13]
                inertia = [inertia[i] + refl * axis[i] ** 2 for i in range(3)]
                p.changeDynamics(self.body, k, localInertiaDiagonal=inertia, physicsClientId=c)
        for jc, k in zip(rig.joints, self.driven):
            p.resetJointState(self.body, k, jc.initial_pos_rad, 0.0, physicsClientId=c)
        self.sensors = [_SensorModel(s, self._link(s.link)) for s in rig.force_sensors]
        self._ext = [(f, self._link(f.link)) for f in rig.external_forces]
        self._imp = [(i, self._link(i.link)) for i in rig.impulses]
        self._zero = [0.0] * len(self.driven)
        self.ext_force_N = np.zeros(len(self._ext))  # last applied magnitudes, for the record

    def link_id(self, name: str) -> int:
        """pybullet link index of a URDF link name (-1: the base); RigError naming the rig file if unknown."""
        return self._link(name)

    def _link(self, name: str) -> int:
        try:
            return self.link_index[name]
        except KeyError:
            raise RigError(f"{self.rig.toml_path.name}: link {name!r} not in {self.rig.urdf_path.name}") from None

    def _build_terrain(self) -> list[int]:
        c = self.client
        ids = []
        for t in self.rig.terrain:
            if t.kind == "plane":
                shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
                ids.append(p.createMultiBody(0, shape, -1, t.position_m, physicsClientId=c))
            elif t.kind == "box":
                half = [s / 2 for s in t.size_m]
                shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.8, 0.3, 0.3, 1], physicsClientId=c)
                ids.append(p.createMultiBody(0, shape, vis, t.position_m, physicsClientId=c))
            elif t.kind == "slope":
                # A plate rising at angle_deg along +x whose top surface meets z = 0 at x = start_m.
                length, width, thick = (t.size_m if min(t.size_m) > 0 else (3.0, 2.0, 0.2))
                a = math.radians(t.angle_deg)
                orn = p.getQuaternionFromEuler([0.0, -a, 0.0])
                cx = t.start_m + (length / 2) * math.cos(a) + (thick / 2) * math.sin(a)
                cz = (length / 2) * math.sin(a) - (thick / 2) * math.cos(a)
                half = [length / 2, width / 2, thick / 2]
                shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
                vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.5, 0.7, 0.5, 1], physicsClientId=c)
                ids.append(p.createMultiBody(0, shape, vis, [cx, t.position_m[1], cz], orn, physicsClientId=c))
        for b in ids:
            p.changeDynamics(b, -1, lateralFriction=self.rig.physics.friction, physicsClientId=c)
        return ids

    # ---- per step ------------------------------------------------------------------------
    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.body, self.driven, physicsClientId=self.client)
        pos, vel = zip(*[s[:2] for s in states])
        return np.array(pos), np.array(vel)

    def apply_torques(self, tau: np.ndarray) -> None:
        p.setJointMotorControlArray(self.body, self.driven, p.TORQUE_CONTROL, forces=tau.tolist(),
                                    physicsClientId=self.client)

    def apply_external(self, t_s: float) -> None:
        c = self.client
        for i, (f, link) in enumerate(self._ext):
            mag = force_profile(f.kind, f.amplitude_N, f.offset_N, f.freq_hz, f.start_s, f.duration_s, t_s)
            self.ext_force_N[i] = mag
            if mag != 0.0:
                pos = self._world_point(link, f.point_m)
                p.applyExternalForce(self.body, link, [mag * d for d in f.direction], pos, p.WORLD_FRAME,
                                     physicsClientId=c)
        for imp, link in self._imp:
            if imp.time_s <= t_s < imp.time_s + imp.duration_s:
                force = [x / imp.duration_s for x in imp.impulse_N_s]
                pos = self._world_point(link, (0.0, 0.0, 0.0))
                p.applyExternalForce(self.body, link, force, pos, p.WORLD_FRAME, physicsClientId=c)

    def _world_point(self, link: int, local: tuple[float, float, float]) -> list[float]:
        c = self.client
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=c)
        else:
            st = p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=c)
            pos, orn = st[4], st[5]
        return list(p.multiplyTransforms(pos, orn, local, [0, 0, 0, 1])[0])

    def step(self) -> None:
        p.stepSimulation(physicsClientId=self.client)

    def sensor_forces(self) -> np.ndarray:
        """Normal force (N) at every sensor point, all sensors concatenated."""
        return np.array([f for forces in self.read_sensors() for f in forces])

    def read_sensors(self) -> list[list[float]]:
        """Normal force (N) at each sensor's points, per sensor: one contact query and one link-state query
        for all sensors (the sensor boards call this every host cycle)."""
        if not self.sensors:
            return []
        c = self.client
        by_link: dict[int, list] = {}
        for cp in p.getContactPoints(bodyA=self.body, physicsClientId=c):
            by_link.setdefault(cp[3], []).append(cp)
        links = [s.link for s in self.sensors if s.link in by_link]
        poses = {}
        if links:
            states = p.getLinkStates(self.body, links, computeForwardKinematics=True, physicsClientId=c)
            poses = {link: (st[4], st[5]) for link, st in zip(links, states)}
        return [s.share(by_link.get(s.link, ()), poses.get(s.link)) for s in self.sensors]

    def sensor_labels(self) -> list[str]:
        return [f"{s.cfg.name}.{label}" for s in self.sensors for label in s.cfg.labels]

    def base_pose(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return pos, p.getEulerFromQuaternion(orn)

    def link_position(self, name: str) -> tuple[float, float, float]:
        link = self._link(name)
        if link == -1:
            return p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)[0]
        return p.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)[4]


def force_profile(kind: str, amp: float, offset: float, freq: float, start: float, dur: float, t: float) -> float:
    if t < start or t >= start + dur:
        return 0.0
    tau = t - start
    if kind == "constant" or kind == "pulse":
        return amp + offset
    if kind == "sine":
        return offset + amp * math.sin(2 * math.pi * freq * tau)
    if kind == "ramp_hold":  # rises to amp in 1/freq s (freq > 0) then holds
        rise = 1.0 / freq if freq > 0 else 0.0
        return offset + (amp * min(1.0, tau / rise) if rise > 0 else amp)
    raise ValueError(kind)


class _SensorModel:
    """One force sensor's sharing of its link's contact forces (module doc); plain floats, no numpy per contact
    (it runs every host cycle for the sensor boards: 3 boards cost ~160 us a cycle with numpy scalars)."""

    def __init__(self, cfg: ForceSensorConfig, link: int) -> None:
        self.cfg = cfg
        self.link = link
        pts = [(float(x), float(y)) for x, y, _ in cfg.points_m]  # 1, 2 or 4 points (rig.py checks)
        self.pts = pts
        self.xmin, self.xmax = min(x for x, _ in pts), max(x for x, _ in pts)
        self.ymin, self.ymax = min(y for _, y in pts), max(y for _, y in pts)
        if len(pts) == 2:
            (ax, ay), (bx, by) = pts
            self._seg = (ax, ay, bx - ax, by - ay, 1.0 / ((bx - ax) ** 2 + (by - ay) ** 2))
        # corner i takes sx (or 1 - sx) along x and sy (or 1 - sy) along y
        self._corner = [(px == self.xmax, py == self.ymax) for px, py in pts]

    def share(self, contacts, pose) -> list[float]:
        """The contact points' normal forces shared out to the sensor points; ``pose``: the link frame's
        (position, quaternion) in the world (None without contacts)."""
        out = [0.0] * len(self.pts)
        if not contacts:
            return out
        (ox, oy, oz), r = pose[0], p.getMatrixFromQuaternion(pose[1])  # r: row-major, columns = link axes
        for cp in contacts:
            fn = cp[9]
            if fn <= 0:
                continue
            dx, dy, dz = cp[5][0] - ox, cp[5][1] - oy, cp[5][2] - oz
            x = r[0] * dx + r[3] * dy + r[6] * dz  # R^T d: the contact point in the link frame
            y = r[1] * dx + r[4] * dy + r[7] * dz
            for i, w in enumerate(self._weights(x, y)):
                out[i] += fn * w
        return out

    def _weights(self, x: float, y: float) -> list[float]:
        n = len(self.pts)
        if n == 1:
            return [1.0]
        if n == 2:
            ax, ay, dx, dy, inv = self._seg
            s = min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) * inv))
            return [1.0 - s, s]
        sx = min(1.0, max(0.0, (x - self.xmin) / (self.xmax - self.xmin)))
        sy = min(1.0, max(0.0, (y - self.ymin) / (self.ymax - self.ymin)))
        return [(sx if hx else 1.0 - sx) * (sy if hy else 1.0 - sy) for hx, hy in self._corner]
