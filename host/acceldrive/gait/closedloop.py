"""Closed loop of the walking reference and the whole-body controller on ideal
acceleration-controlled joints (what the drives' disturbance observers provide).

Plant: q'' = g_a q''_ref + d(t) per joint (``acc_gain`` = 1 and d = 0 is the ideal
double integrator), integrated exactly over each sample of ``dt_s``.  At each support
changeover the new stance sole's world pose is taken from the current kinematics, so the
world frame stays continuous (the sole is not assumed flat).

Also computes the multi-body ZMP of the mass points (the thesis's mass-system model),

    ZMP_xy = sum m_i (p_xy,i (z''_i + g) - z_i p''_xy,i) / sum m_i (z''_i + g),

with the accelerations by central differences of the logged positions, and checks it
against the support polygon (the stance sole, or the hull of both soles in double
support).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from acceldrive.gait.biped import BipedModel, nominal_posture
from acceldrive.gait.errors import InvalidParameter
from acceldrive.gait.params import G_M_S2
from acceldrive.gait.stepping import zmp_in_area
from acceldrive.gait.walker import VspWalker
from acceldrive.gait.wholebody import WholeBodyController


class GaitLoop:
    """What the host loop calls every cycle: walking reference + whole-body control.

    Holds the only state the controller needs besides the measured joints: which foot is
    the stance and where its sole is (taken from the kinematics at each support changeover,
    so the world frame stays continuous).  ``cycle(t, q, qd)`` returns the
    :class:`~acceldrive.gait.wholebody.WbcOutput` whose ``qdd_ref_rad_s2`` goes to the drives
    as acceleration references (joint order :data:`~acceldrive.gait.biped.JOINT_NAMES`)."""

    def __init__(self, walker: VspWalker, ctl: WholeBodyController | None = None, t_start_s: float = 0.0) -> None:
        self.walker = walker
        self.ctl = ctl or WholeBodyController()
        s = walker.sample(t_start_s)
        self.stance = s.stance
        self.stance_R = np.eye(3)
        self.stance_p_m = s.stance_sole_m.copy()
        self.replan_pending = False
        #: the COG (x, y) position and velocity to replan from instead of the measured ones (set with
        #: replan_pending, used once)
        self.replan_state: tuple[np.ndarray, np.ndarray] | None = None
        self.replans: list[tuple[float, int]] = []  # (time, cycle) of each replanning (2.4.1)

    def observe_zmp(self, zmp_m: np.ndarray, margin_m: float = 0.0) -> bool:
        """Replanning trigger of 2.4.1: when the measured ZMP (x, y, world) leaves the stance
        sole, the next :meth:`cycle` replans from the *measured* COG state
        (:meth:`VspWalker.replan_at`: the trajectory becomes passive to the disturbance) and the
        footholds after the one in swing are replanned.  Returns True if a replan is pending."""
        p = self.ctl.model.params
        half = np.array([p.sole_width_m / 2.0, p.sole_length_m / 2.0]) - margin_m  # the stable area
        c = self.stance_p_m[:2]
        if not zmp_in_area(np.asarray(zmp_m, dtype=float), c - half, c + half):
            self.replan_pending = True
        return self.replan_pending

    def initial_state(self, t_s: float, cog_offset_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles and velocities that put the robot on the reference at t (for a start)."""
        s = self.walker.sample(t_s)
        ref = s.task if cog_offset_m is None else replace(s.task, cog_p_m=s.task.cog_p_m + np.asarray(cog_offset_m))
        q = self.ctl.solve_posture(nominal_posture(1.0), s.stance, ref, self.stance_R, self.stance_p_m)
        _, J, _ = self.ctl.task_state(q, np.zeros(10), s.stance, self.stance_R, self.stance_p_m)
        xd = np.concatenate([s.task.cog_v_m_s, [0.0, 0.0], s.task.swing_v_m_s, [0.0, 0.0]])
        return q, np.linalg.solve(J, xd)

    def observe_trunk_attitude(self, q: np.ndarray, trunk_R_noyaw: np.ndarray) -> np.ndarray:
        """Take the stance sole's attitude from a measured trunk attitude instead of assuming the
        sole stays as it landed: with R_p the pelvis attitude the joints give for the current sole
        attitude R_s, and R_m the measured one (roll and pitch from the IMU, yaw kept from the
        kinematics, which the IMU does not give), the sole is at R_m R_p^T R_s.  A sole rolling
        on its edge then shows in the COG, trunk and swing-sole estimates the tasks close on.
        ``trunk_R_noyaw``: Ry(pitch) Rx(roll) in this model's axes (x lateral, y travel, z up)
        with the yaw left out.  Returns the new stance-sole attitude."""
        Rps = self.ctl.model.fk(q, self.stance).pelvis_R  # pelvis attitude with the sole flat: R_p = R_s Rps
        Rp = self.stance_R @ Rps
        yaw = math.atan2(-Rp[0, 1], Rp[1, 1])  # heading of the pelvis's travel axis (y) about z
        cz, sz = math.cos(yaw), math.sin(yaw)
        Rm = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]]) @ np.asarray(trunk_R_noyaw, dtype=float)
        # R_m R_p^T R_s = R_m Rps^T: written without the old R_s, so rounding cannot compound cycle to cycle
        self.stance_R = Rm @ Rps.T
        return self.stance_R

    def cycle(self, t_s: float, q: np.ndarray, qd: np.ndarray):
        """One control cycle at time t from the measured joint state."""
        s = self.walker.sample(t_s)
        if self.replan_pending:  # the COG state measured through the joints, stance sole fixed
            fk, _, xd = self.ctl.task_state(q, qd, self.stance, self.stance_R, self.stance_p_m)
            cog_xy, v_xy = (fk.cog_m[:2], xd[:2]) if self.replan_state is None else self.replan_state
            self.replan_state = None
            c = self.walker.replan_at(t_s, cog_xy, v_xy)
            if c >= 0:  # (a walker may decline, e.g. before it walks at full speed)
                self.replans.append((t_s, c))
            self.replan_pending = False
            s = self.walker.sample(t_s)
        if s.stance != self.stance:  # support changeover: the new stance sole stays where it is
            fk = self.ctl.model.fk(q, self.stance, self.stance_R, self.stance_p_m)
            self.stance_R, self.stance_p_m = fk.sole_R[s.stance].copy(), fk.sole_p_m[s.stance].copy()
            self.stance = s.stance
        return self.ctl.acc_ref(q, qd, self.stance, s.task, self.stance_R, self.stance_p_m), s


@dataclass
class ClosedLoopLog:
    """Per-sample logs (N samples)."""

    t_s: np.ndarray
    task_err: np.ndarray  # (N, 10): m / rad
    cog_m: np.ndarray  # (N, 3) measured
    cog_ref_m: np.ndarray  # (N, 3)
    qdd_ref: np.ndarray  # (N, 10) rad/s^2
    mass_p_m: np.ndarray  # (N, 11, 3)
    stance: np.ndarray  # (N,)
    double_support: np.ndarray  # (N,) bool
    soles_m: np.ndarray  # (N, 2, 3) measured sole centres (right, left)
    saturated: int


def run_walk(walker: VspWalker, ctl: WholeBodyController | None = None, dt_s: float = 1e-3,
             acc_gain: float = 1.0, acc_disturbance_rad_s2: np.ndarray | None = None,
             cog_offset_m: np.ndarray | None = None, t_end_s: float | None = None,
             t_start_s: float = 0.0) -> ClosedLoopLog:
    """Walk the planned reference from ``t_start_s`` (module docstring), the stance sole flat on
    its foothold then.  ``cog_offset_m`` starts the robot displaced from the reference (the
    posture is solved for reference + offset)."""
    if not dt_s > 0.0:
        raise InvalidParameter(f"dt_s must be > 0 s, got {dt_s}")
    ctl = ctl or WholeBodyController()
    loop = GaitLoop(walker, ctl, t_start_s)
    q, qd = loop.initial_state(t_start_s, cog_offset_m)
    dist = np.zeros(10) if acc_disturbance_rad_s2 is None else np.asarray(acc_disturbance_rad_s2, dtype=float)
    n = int(round(((walker.duration_s if t_end_s is None else t_end_s) - t_start_s) / dt_s))
    logs = {k: [] for k in ("t", "err", "cog", "ref", "qdd", "mass", "stance", "ds", "soles")}
    sat = 0
    for i in range(n):
        t = t_start_s + i * dt_s
        out, s = loop.cycle(t, q, qd)
        sat += int(out.saturated)
        a = acc_gain * out.qdd_ref_rad_s2 + dist
        q = q + qd * dt_s + 0.5 * a * dt_s * dt_s
        qd = qd + a * dt_s
        fk = out.fk
        logs["t"].append(t)
        logs["err"].append(out.task_err)
        logs["cog"].append(fk.cog_m)
        logs["ref"].append(s.task.cog_p_m)
        logs["qdd"].append(out.qdd_ref_rad_s2)
        logs["mass"].append(fk.mass_p_m)
        logs["stance"].append(loop.stance)
        logs["ds"].append(s.double_support)
        logs["soles"].append(fk.sole_p_m)
    return ClosedLoopLog(np.array(logs["t"]), np.array(logs["err"]), np.array(logs["cog"]), np.array(logs["ref"]),
                         np.array(logs["qdd"]), np.array(logs["mass"]), np.array(logs["stance"]),
                         np.array(logs["ds"]), np.array(logs["soles"]), sat)


def multibody_zmp_m(log: ClosedLoopLog, model: BipedModel) -> np.ndarray:
    """(N-2, 2) ZMP of the mass points for samples 1..N-2 (central differences)."""
    dt = float(log.t_s[1] - log.t_s[0])
    p = log.mass_p_m
    acc = (p[2:] - 2.0 * p[1:-1] + p[:-2]) / (dt * dt)
    m = model.masses_kg[None, :]
    pz, az = p[1:-1, :, 2], acc[:, :, 2]
    den = np.sum(m * (az + G_M_S2), axis=1)
    zx = np.sum(m * (p[1:-1, :, 0] * (az + G_M_S2) - pz * acc[:, :, 0]), axis=1) / den
    zy = np.sum(m * (p[1:-1, :, 1] * (az + G_M_S2) - pz * acc[:, :, 1]), axis=1) / den
    return np.stack([zx, zy], axis=1)


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, monotone chain."""
    pts = sorted(map(tuple, points))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for pt in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], pt) <= 0:
            lower.pop()
        lower.append(pt)
    for pt in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], pt) <= 0:
            upper.pop()
        upper.append(pt)
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(sole_centres_m: list[np.ndarray], length_m: float, width_m: float) -> np.ndarray:
    """Convex hull of the sole rectangles (no yaw: edges along x and y)."""
    corners = []
    for c in sole_centres_m:
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                corners.append((c[0] + sx * width_m / 2.0, c[1] + sy * length_m / 2.0))
    return _hull(np.array(corners))


def polygon_margin_m(pt: np.ndarray, poly: np.ndarray) -> float:
    """Signed distance from pt to the nearest edge line of the counter-clockwise convex polygon
    (> 0 inside, < 0 outside; the smallest over the edges)."""
    a = np.asarray(poly, dtype=float)
    e = np.roll(a, -1, axis=0) - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]  # inward normals for CCW
    return float(np.min(np.einsum("ij,ij->i", np.asarray(pt, dtype=float)[None, :] - a, n)))


def inside_convex(pt: np.ndarray, poly: np.ndarray, margin_m: float = 0.0) -> bool:
    """True if pt is inside the counter-clockwise polygon by at least ``margin_m``."""
    return polygon_margin_m(pt, poly) >= margin_m


def zmp_inside_fraction(log: ClosedLoopLog, model: BipedModel, single_support_only: bool = True) -> float:
    """Fraction of (single-support) samples with the multi-body ZMP inside the support polygon."""
    zmp = multibody_zmp_m(log, model)
    L, W = model.params.sole_length_m, model.params.sole_width_m
    n_in, n_all = 0, 0
    for k in range(len(zmp)):
        i = k + 1
        if single_support_only and log.double_support[i]:
            continue
        soles = log.soles_m[i]
        if log.double_support[i]:
            poly = support_polygon([soles[0], soles[1]], L, W)
        else:
            poly = support_polygon([soles[log.stance[i]]], L, W)
        n_all += 1
        n_in += int(inside_convex(zmp[k], poly))
    return n_in / max(n_all, 1)


def shoved_walk(params, t_push_s: float, dv_m_s: float, ctl: WholeBodyController | None = None,
                n_cycles: int = 8, dt_s: float = 1e-3):
    """Walk on double-integrator joints and shove: at ``t_push_s`` the COG's lateral velocity jumps
    by ``dv_m_s`` (the joints take the velocity J^-1 dx), the measured ZMP is reported out of the
    sole and :class:`GaitLoop` replans (2.4.1).  Returns (walker, nominal footholds, loop,
    per-sample max COG task error [m], largest swing-reference step between samples [m],
    number of saturated cycles)."""
    ctl = ctl or WholeBodyController()
    w = VspWalker(params, n_cycles=n_cycles)
    nominal = w.footholds.copy()
    loop = GaitLoop(w, ctl)
    q, qd = loop.initial_state(0.0)
    err, sw_prev, stance_prev, sw_jump, sat = [], None, None, 0.0, 0
    for i in range(int(round(w.duration_s / dt_s))):
        t = i * dt_s
        if abs(t - t_push_s) < 0.5 * dt_s:
            _, J, _ = ctl.task_state(q, qd, loop.stance, loop.stance_R, loop.stance_p_m)
            dx = np.zeros(10)
            dx[0] = dv_m_s
            qd = qd + np.linalg.solve(J, dx)
            loop.observe_zmp(np.array([loop.stance_p_m[0] + 0.5, loop.stance_p_m[1]]))
        out, s = loop.cycle(t, q, qd)
        sat += int(out.saturated)
        err.append(np.abs(out.task_err[:3]).max())
        if sw_prev is not None and s.stance == stance_prev:
            sw_jump = max(sw_jump, float(np.abs(s.task.swing_p_m - sw_prev).max()))
        sw_prev, stance_prev = s.task.swing_p_m.copy(), s.stance
        a = out.qdd_ref_rad_s2
        q, qd = q + qd * dt_s + 0.5 * a * dt_s * dt_s, qd + a * dt_s
    return w, nominal, loop, np.array(err), sw_jump, sat
