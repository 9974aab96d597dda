"""Whole-body resolved-acceleration control of the 10-DOF biped (thesis 2.2.1, in the manner of 2.71-2.72).

Tasks (10 rows, as listed in 2.2.1: "3 DOF of swing leg tip position, 2 DOF of swing leg
tip attitude, 3 DOF of COG position, 2 DOF of trunk attitude"):

    x = [COG (3) | trunk attitude (2) | swing-sole position (3) | swing-sole attitude (2)]

The attitudes are the x and y components (rotation about the lateral and travel axes)
of the orientation error; the robot has no yaw joint, so the z component is not a task.

    (2.71)  x''_ref = x''_cmd + K_p (x_cmd - x_res) + K_v (x'_cmd - x'_res)
    (2.72)  read at acceleration level:  q''_ref = J^-1 (x''_ref - J' q')

(2.71) is printed without the feed-forward x''_cmd and (2.72) at velocity level for the 2-D
leg of section 2.6; the drives of this project take *acceleration* references (their
disturbance observers make each joint an ideal double integrator), so we resolve the
task acceleration, with the planned acceleration fed forward (the LIPM and swing
trajectories are twice differentiable).  Gains default to Table 2.5: K_p = 900 1/s^2,
K_v = 60 1/s (critically damped at 30 rad/s).  x_res and x'_res = J q' come from the
measured joint state through :class:`~acceldrive.gait.biped.BipedModel` with the stance
sole fixed.  J^-1 is a damped least-squares inverse (damping ``damping``), so a
near-singular posture (straight knee) degrades smoothly instead of blowing up.

Everything here is a pure function of (q, q', stance pose, references): the host loop
can call :meth:`WholeBodyController.acc_ref` every 1 kHz cycle and send the result as
acceleration references.  A result beyond the protocol's reference range
(int16 x 0.05 rad/s^2 per LSB, protocol v1) is clamped and flagged ``saturated``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acceldrive.gait.biped import N_JOINTS, BipedFK, BipedModel, rotvec
from acceldrive.gait.errors import InvalidParameter, KinematicsError

#: largest joint acceleration reference a protocol v1 slot carries [rad/s^2] (32767 x 0.05)
ACC_REF_LIMIT_RAD_S2: float = 32767 * 0.05


@dataclass(frozen=True)
class WbcGains:
    """Task-space PD gains of (2.71), Table 2.5 by default."""

    kp_1_s2: float = 900.0
    kv_1_s: float = 60.0


@dataclass
class TaskRef:
    """Commanded task trajectory at one instant (world frame, SI units)."""

    cog_p_m: np.ndarray
    cog_v_m_s: np.ndarray
    cog_a_m_s2: np.ndarray
    swing_p_m: np.ndarray
    swing_v_m_s: np.ndarray
    swing_a_m_s2: np.ndarray
    trunk_R: np.ndarray = field(default_factory=lambda: np.eye(3))
    swing_R: np.ndarray = field(default_factory=lambda: np.eye(3))


@dataclass(frozen=True)
class WbcOutput:
    """One control cycle's result."""

    qdd_ref_rad_s2: np.ndarray  # (10,) joint acceleration references
    task_err: np.ndarray  # (10,) x_cmd - x_res: m for positions, rad for attitudes
    task_vel: np.ndarray  # (10,) J q'
    fk: BipedFK
    saturated: bool


def _task_jacobian(model: BipedModel, fk: BipedFK) -> np.ndarray:
    J_cog, J_tr_w, J_sw_p, J_sw_w = model.jacobians(fk)
    return np.vstack([J_cog, J_tr_w[:2], J_sw_p, J_sw_w[:2]])


class WholeBodyController:
    """Resolved-acceleration control of COG, trunk attitude and swing sole (module docstring)."""

    def __init__(self, model: BipedModel | None = None, gains: WbcGains | None = None,
                 damping: float = 1e-3, jdot_eps_s: float = 1e-6) -> None:
        self.model = model or BipedModel()
        self.gains = gains or WbcGains()
        if not (self.gains.kp_1_s2 >= 0.0 and self.gains.kv_1_s >= 0.0):
            raise InvalidParameter(f"gains must be >= 0, got {self.gains}")
        self.damping = float(damping)
        self.eps = float(jdot_eps_s)

    def task_state(self, q: np.ndarray, qd: np.ndarray, stance: int, stance_R: np.ndarray | None,
                   stance_p_m: np.ndarray | None) -> tuple[BipedFK, np.ndarray, np.ndarray]:
        """Forward kinematics, task Jacobian and task velocity J q'."""
        fk = self.model.fk(q, stance, stance_R, stance_p_m)
        J = _task_jacobian(self.model, fk)
        return fk, J, J @ qd

    def row_gains(self) -> tuple[float | np.ndarray, float | np.ndarray]:
        """(kp, kv) of (2.71) for the 10 task rows (COG 3, trunk 2, swing sole 5): one scalar each here;
        a subclass may return per-row arrays."""
        return self.gains.kp_1_s2, self.gains.kv_1_s

    def acc_ref(self, q: np.ndarray, qd: np.ndarray, stance: int, ref: TaskRef,
                stance_R: np.ndarray | None = None, stance_p_m: np.ndarray | None = None) -> WbcOutput:
        """Joint acceleration references for one cycle (pure function of its arguments)."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if qd.shape != (N_JOINTS,) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise InvalidParameter(f"joint state must be {N_JOINTS} finite angles and velocities, "
                                   f"got q{q.shape}, qd{qd.shape}")
        fk, J, xd = self.task_state(q, qd, stance, stance_R, stance_p_m)
        # J' q' by a forward difference of J along q'
        fk2 = self.model.fk(q + self.eps * qd, stance, stance_R, stance_p_m)
        jdqd = (_task_jacobian(self.model, fk2) - J) @ qd / self.eps
        swing = 1 - stance
        e_tr = rotvec(ref.trunk_R @ fk.pelvis_R.T)
        e_sw = rotvec(ref.swing_R @ fk.sole_R[swing].T)
        err = np.concatenate([np.asarray(ref.cog_p_m) - fk.cog_m, e_tr[:2],
                              np.asarray(ref.swing_p_m) - fk.sole_p_m[swing], e_sw[:2]])
        v_cmd = np.concatenate([ref.cog_v_m_s, np.zeros(2), ref.swing_v_m_s, np.zeros(2)])
        a_cmd = np.concatenate([ref.cog_a_m_s2, np.zeros(2), ref.swing_a_m_s2, np.zeros(2)])
        kp, kv = self.row_gains()
        a_ref = a_cmd + kp * err + kv * (v_cmd - xd)  # (2.71) + feed-forward
        rhs = a_ref - jdqd
        lam2 = self.damping ** 2
        try:
            qdd = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(N_JOINTS), rhs)  # (2.72), damped
        except np.linalg.LinAlgError as exc:
            raise KinematicsError(f"task Jacobian singular at q = {np.round(q, 4).tolist()} rad") from exc
        sat = bool(np.any(np.abs(qdd) > ACC_REF_LIMIT_RAD_S2))
        if sat:
            qdd = np.clip(qdd, -ACC_REF_LIMIT_RAD_S2, ACC_REF_LIMIT_RAD_S2)
        return WbcOutput(qdd, err, xd, fk, sat)

    def solve_posture(self, q0: np.ndarray, stance: int, ref: TaskRef, stance_R: np.ndarray | None = None,
                      stance_p_m: np.ndarray | None = None, iters: int = 50, tol: float = 1e-10) -> np.ndarray:
        """Joint angles putting the tasks at ``ref``'s positions (Newton on the same Jacobian).
        Raises KinematicsError if the target is not reached (out of the workspace)."""
        q = np.asarray(q0, dtype=float).copy()
        swing = 1 - stance
        for _ in range(iters):
            fk = self.model.fk(q, stance, stance_R, stance_p_m)
            e_tr = rotvec(ref.trunk_R @ fk.pelvis_R.T)
            e_sw = rotvec(ref.swing_R @ fk.sole_R[swing].T)
            err = np.concatenate([np.asarray(ref.cog_p_m) - fk.cog_m, e_tr[:2],
                                  np.asarray(ref.swing_p_m) - fk.sole_p_m[swing], e_sw[:2]])
            if np.max(np.abs(err)) < tol:
                return q
            J = _task_jacobian(self.model, fk)
            q = q + np.linalg.lstsq(J, err, rcond=None)[0]
        raise KinematicsError(f"posture for the commanded tasks not reached, residual {np.max(np.abs(err)):.2e} "
                              "(target out of the workspace or singular)")
