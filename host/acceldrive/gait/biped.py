"""Kinematic mass-point model of the 10-DOF biped of Tables 2.1 and 2.2 (thesis 2.2.1, Fig. 2-2).

The robot is "a mass system which has its mass on the COG of each link" (2.2.1).  Axes as
in the thesis: x lateral, y travel, z up.  Per leg, from the pelvis down, five joints:

    0 hip roll   (axis y)   waist joint link   2.6 kg, COG 0.020 m above the joint
    1 hip pitch  (axis x)   upper link (thigh) 3.5 kg, 0.30 m, COG 0.126 m below
    2 knee pitch (axis -x)  lower link (shank) 3.4 kg, 0.30 m, COG 0.095 m below
    3 ankle pitch(axis x)   ankle joint link   2.6 kg, COG 0.020 m above the joint
    4 ankle roll (axis y)   foot               2.0 kg, 0.12 m to the sole, COG 0.023 m below

so 3 pitch joints per leg = 6 DOF sagittal and 2 roll joints per leg = 4 DOF frontal, no
yaw.  The trunk (15.0 kg, COG 0.200 m above the hip axis) is the base link; the hips are
``hip_width_m`` apart (ASSUMED, see params).  Joint vector q (10): right leg 0..4, left
leg 5..9; the right leg is on +x.  Knee angles are positive when bent (axis -x), hip
pitch positive swings the leg forward (+y).

Stance-foot model.  The controller only measures joint states, so the support foot's
sole is taken as fixed at a known world pose (flat on the foothold, or wherever it was
at the support changeover).  World poses follow from that, and every Jacobian is the
one of the closed chain "stance sole -> stance leg -> pelvis -> swing leg":

    joint j of the swing leg:   v_p = a_j x (p - o_j)  for points below j,  w += a_j
    joint j of the stance leg:  v_p = -a_j x (p - o_j) for points above j   w -= a_j
                                (turning joint j moves the parent about the fixed child)

with a_j, o_j the world axis and origin of joint j.  The COG Jacobian is the
mass-weighted sum over the link mass points.  J' q' is taken by a forward difference of
J along q' (one extra evaluation), which is exact to O(eps |q'|^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acceldrive.gait.errors import InvalidParameter
from acceldrive.gait.params import Biped3DParams

N_JOINTS = 10
JOINT_NAMES: tuple[str, ...] = tuple(f"{side}_{j}" for side in ("r", "l")
                                     for j in ("hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch", "ankle_roll"))
RIGHT, LEFT = 0, 1

#: Our joint -> (joint of hil_sim/rigs/biped3d.urdf, sign).  The rig uses the URDF habit x forward,
#: y left, z up; ours is the thesis's x lateral (right), y travel, z up, so rig (x, y, z) = ours
#: (y, -x, z).  Roll axes (our +y = rig +x) keep their sign; pitch axes (our +x = rig -y, knee
#: -x = rig +y) give rig hip/ankle pitch = -ours and rig knee = +ours.
SIM_BIPED3D_JOINTS: dict[str, tuple[str, float]] = {}
for _side, _s in (("r", "r"), ("l", "l")):
    SIM_BIPED3D_JOINTS.update({f"{_side}_hip_roll": (f"hip_roll_{_s}", 1.0), f"{_side}_hip_pitch": (f"hip_pitch_{_s}", -1.0),
                               f"{_side}_knee_pitch": (f"knee_pitch_{_s}", 1.0),
                               f"{_side}_ankle_pitch": (f"ankle_pitch_{_s}", -1.0),
                               f"{_side}_ankle_roll": (f"ankle_roll_{_s}", 1.0)})


def to_sim_joints(values: np.ndarray) -> dict[str, float]:
    """Our 10-vector (angles, velocities or acceleration references) -> rig joint name -> value."""
    v = np.asarray(values, dtype=float)
    return {SIM_BIPED3D_JOINTS[n][0]: SIM_BIPED3D_JOINTS[n][1] * float(v[i]) for i, n in enumerate(JOINT_NAMES)}


def from_sim_joints(values: dict[str, float]) -> np.ndarray:
    """Rig joint name -> value -> our 10-vector; KeyError names a missing rig joint."""
    return np.array([SIM_BIPED3D_JOINTS[n][1] * float(values[SIM_BIPED3D_JOINTS[n][0]]) for n in JOINT_NAMES])

_EX, _EY = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
#: joint axes in the parent frame, chain order pelvis -> foot
_AXES = (_EY, _EX, -_EX, _EX, _EY)


def rot(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    C = 1.0 - c
    return np.array([[c + x * x * C, x * y * C - z * s, x * z * C + y * s],
                     [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
                     [z * x * C - y * s, z * y * C + x * s, c + z * z * C]])


def rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vector (axis x angle, rad) of a rotation matrix (log map; angles below pi)."""
    r = R.tolist()
    cos_t = max(-1.0, min(1.0, (r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0))
    t = math.acos(cos_t)
    k = 0.5 if t < 1e-9 else t / (2.0 * math.sin(t))
    return np.array([k * (r[2][1] - r[1][2]), k * (r[0][2] - r[2][0]), k * (r[1][0] - r[0][1])])


@dataclass(frozen=True)
class BipedFK:
    """World kinematics for one joint configuration with a given stance foot."""

    stance: int  # RIGHT or LEFT
    pelvis_R: np.ndarray
    pelvis_p_m: np.ndarray
    joint_o_m: np.ndarray  # (10, 3) world joint origins, right leg then left
    joint_a: np.ndarray  # (10, 3) world joint axes
    mass_p_m: np.ndarray  # (11, 3) mass points: trunk, right links 0..4, left links 0..4
    sole_R: tuple[np.ndarray, np.ndarray]  # right, left sole rotations
    sole_p_m: np.ndarray  # (2, 3) right, left sole centres
    cog_m: np.ndarray  # (3,)


class BipedModel:
    """Mass-point kinematics of the Table 2.1 biped (module docstring)."""

    def __init__(self, params: Biped3DParams | None = None) -> None:
        p = params or Biped3DParams()
        self.params = p
        # link mass and COG offset in its own frame (chain order 0..4 per leg)
        self.link_mass_kg = np.array([p.waist.mass_kg, p.thigh.mass_kg, p.shank.mass_kg, p.ankle.mass_kg, p.foot.mass_kg])
        self.link_cog = np.array([[0.0, 0.0, -p.waist.cog_from_upper_m], [0.0, 0.0, -p.thigh.cog_from_upper_m],
                                  [0.0, 0.0, -p.shank.cog_from_upper_m], [0.0, 0.0, -p.ankle.cog_from_upper_m],
                                  [0.0, 0.0, -p.foot.cog_from_upper_m]])
        # offset from joint k to joint k+1 in link k's frame (hip roll/pitch and ankle pitch/roll coincide)
        self.link_next = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -p.thigh.length_m], [0.0, 0.0, -p.shank.length_m],
                                   [0.0, 0.0, 0.0], [0.0, 0.0, -p.foot.length_m]])  # last: ankle roll -> sole
        self.masses_kg = np.concatenate([[p.trunk.mass_kg], self.link_mass_kg, self.link_mass_kg])
        self.total_mass_kg = float(self.masses_kg.sum())
        self._mass_frac = self.masses_kg / self.total_mass_kg
        self.trunk_cog = np.array([0.0, 0.0, p.trunk.cog_from_upper_m])
        self.hip = (np.array([p.hip_width_m / 2.0, 0.0, 0.0]), np.array([-p.hip_width_m / 2.0, 0.0, 0.0]))
        # dependency masks (10 joints x 11 mass points, and x 2 soles) for each stance foot
        self._masks = {RIGHT: self._dep_masks(RIGHT), LEFT: self._dep_masks(LEFT)}
        self._wts, self._wsum = {}, {}
        for st in (RIGHT, LEFT):
            m, sm = self._masks[st]
            w = m * self.masses_kg[None, :] / self.total_mass_kg
            stv = np.zeros(N_JOINTS)
            stv[st * 5:(st + 1) * 5] = -1.0
            self._wts[st] = (w, sm[:, 1 - st].copy(), stv)
            self._wsum[st] = w.sum(axis=1)

    # ------------------------------------------------------------------ pelvis-frame chain
    def _leg_chain(self, leg: int, q5: np.ndarray):
        """Pelvis-frame joint origins/axes, link COGs and sole pose of one leg.

        Closed form (the three pitch axes are parallel): with b = q0 (hip roll) and the
        cumulative pitch angles a1 = q1, a2 = q1 - q2, a3 = q1 - q2 + q3, link k's frame is
        Ry(b) Rx(a_k) (the foot's Ry(b) Rx(a3) Ry(q4)); this is the generic chain product of
        ``_leg_chain_generic`` (checked equal in tests/gait/test_biped.py) without its matrix products."""
        q0, q1, q2, q3, q4 = (float(v) for v in q5)
        cb, sb = math.cos(q0), math.sin(q0)
        a1, a2 = q1, q1 - q2
        a3 = a2 + q3
        c1, s1, c2, s2, c3, s3 = math.cos(a1), math.sin(a1), math.cos(a2), math.sin(a2), math.cos(a3), math.sin(a3)
        c4, s4 = math.cos(q4), math.sin(q4)
        hx = self.hip[leg][0]
        L1, L2, Lf = self.params.thigh.length_m, self.params.shank.length_m, self.params.foot.length_m
        cw, ct, cs, ca, cf = (float(-v[2]) for v in self.link_cog)  # signed offsets along -z of each link

        def down(c: float, s: float, length: float) -> tuple[float, float, float]:
            # Ry(b) Rx(a) (0, 0, -length)
            y, z = length * s, -length * c
            return (z * sb, y, z * cb)

        o_hip = (hx, 0.0, 0.0)
        k = down(c1, s1, L1)
        o_knee = (hx + k[0], k[1], k[2])
        a = down(c2, s2, L2)
        o_ank = (o_knee[0] + a[0], o_knee[1] + a[1], o_knee[2] + a[2])
        # foot frame Ry(b) Rx(a3) Ry(q4): its -z axis
        fx, fy, fz = -s4, c4 * s3, -c4 * c3  # Rx(a3) Ry(q4) (0, 0, -1)
        fdir = (fx * cb + fz * sb, fy, -fx * sb + fz * cb)
        sole = (o_ank[0] + Lf * fdir[0], o_ank[1] + Lf * fdir[1], o_ank[2] + Lf * fdir[2])
        w = (-sb, 0.0, -cb)  # the waist link's -z: Ry(b) (0, 0, -1)
        t_ = down(c1, s1, 1.0)
        sh = down(c2, s2, 1.0)
        an = down(c3, s3, 1.0)
        cogs = np.array([[hx + cw * w[0], cw * w[1], cw * w[2]],
                         [hx + ct * t_[0], ct * t_[1], ct * t_[2]],
                         [o_knee[0] + cs * sh[0], o_knee[1] + cs * sh[1], o_knee[2] + cs * sh[2]],
                         [o_ank[0] + ca * an[0], o_ank[1] + ca * an[1], o_ank[2] + ca * an[2]],
                         [o_ank[0] + cf * fdir[0], o_ank[1] + cf * fdir[1], o_ank[2] + cf * fdir[2]]])
        origins = np.array([o_hip, o_hip, o_knee, o_ank, o_ank])
        # axes: hip roll y; pitch axes Ry(b) x = (cb, 0, -sb) (knee negated); ankle roll Ry(b) Rx(a3) y
        px = (cb, 0.0, -sb)
        ry = (sb * s3, c3, cb * s3)  # Ry(b) (0, c3, s3)
        axes = np.array([(0.0, 1.0, 0.0), px, (-cb, 0.0, sb), px, ry])
        # sole rotation Ry(b) Rx(a3) Ry(q4)
        Ryb = np.array([[cb, 0.0, sb], [0.0, 1.0, 0.0], [-sb, 0.0, cb]])
        Rxa = np.array([[1.0, 0.0, 0.0], [0.0, c3, -s3], [0.0, s3, c3]])
        Ry4 = np.array([[c4, 0.0, s4], [0.0, 1.0, 0.0], [-s4, 0.0, c4]])
        return origins, axes, cogs, Ryb @ Rxa @ Ry4, np.array(sole)

    def _leg_chain_generic(self, leg: int, q5: np.ndarray):
        """Reference implementation: the chain product joint by joint (used by the tests)."""
        R = np.eye(3)
        o = self.hip[leg].copy()
        origins, axes, cogs = [], [], []
        for k in range(5):
            a = R @ _AXES[k]
            origins.append(o.copy())
            axes.append(a)
            R = R @ rot(_AXES[k], q5[k])
            cogs.append(o + R @ self.link_cog[k])
            o = o + R @ self.link_next[k]
        return np.array(origins), np.array(axes), np.array(cogs), R, o

    @staticmethod
    def _dep_masks(stance: int) -> tuple[np.ndarray, np.ndarray]:
        """sign[j, point]: +1/-1 where joint j moves the point (with the stance sole fixed), 0 otherwise."""
        m = np.zeros((N_JOINTS, 11))
        s = np.zeros((N_JOINTS, 2))
        swing = 1 - stance
        for k in range(5):
            js = stance * 5 + k  # stance joint k: moves trunk, the swing leg and stance links above it
            m[js, 0] = -1.0
            m[js, 1 + swing * 5: 6 + swing * 5] = -1.0
            m[js, 1 + stance * 5: 1 + stance * 5 + k] = -1.0  # stance links 0..k-1 (link k is below joint k)
            s[js, swing] = -1.0
            jw = swing * 5 + k  # swing joint k: moves swing links k..4 and the swing sole
            m[jw, 1 + swing * 5 + k: 6 + swing * 5] = 1.0
            s[jw, swing] = 1.0
        return m, s

    def fk(self, q: np.ndarray, stance: int, stance_R: np.ndarray | None = None,
           stance_p_m: np.ndarray | None = None) -> BipedFK:
        """World kinematics with the stance sole at (stance_R, stance_p_m) (flat at the origin by default)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (N_JOINTS,):
            raise InvalidParameter(f"joint vector must have {N_JOINTS} angles [rad], got shape {q.shape}")
        if stance not in (RIGHT, LEFT):
            raise InvalidParameter(f"stance must be RIGHT (0) or LEFT (1), got {stance!r}")
        Rs_w = np.eye(3) if stance_R is None else np.asarray(stance_R, dtype=float)
        ps_w = np.zeros(3) if stance_p_m is None else np.asarray(stance_p_m, dtype=float)
        chains = [self._leg_chain(leg, q[leg * 5:(leg + 1) * 5]) for leg in (RIGHT, LEFT)]
        _, _, _, R_sole_p, p_sole_p = chains[stance]
        Rp = Rs_w @ R_sole_p.T
        pp = ps_w - Rp @ p_sole_p
        o = np.vstack([chains[0][0], chains[1][0]]) @ Rp.T + pp
        a = np.vstack([chains[0][1], chains[1][1]]) @ Rp.T
        pts = np.vstack([self.trunk_cog[None, :], chains[0][2], chains[1][2]]) @ Rp.T + pp
        soles_R = (Rp @ chains[0][3], Rp @ chains[1][3])
        soles_p = np.vstack([chains[0][4], chains[1][4]]) @ Rp.T + pp
        cog = self._mass_frac @ pts
        return BipedFK(stance, Rp, pp, o, a, pts, soles_R, soles_p, cog)

    def jacobians(self, fk: BipedFK) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(J_cog 3x10, J_trunk_w 3x10, J_swing_p 3x10, J_swing_w 3x10) with the stance sole fixed.

        COG column j: a_j x (sum_p w_jp p - (sum_p w_jp) o_j), w_jp = sign_jp m_p / M."""
        wts, s, st = self._wts[fk.stance]
        swing = 1 - fk.stance
        o, a = fk.joint_o_m, fk.joint_a
        d_cog = wts @ fk.mass_p_m - self._wsum[fk.stance][:, None] * o  # (10, 3)
        d_sw = (fk.sole_p_m[swing][None, :] - o) * s[:, None]
        d = np.vstack([d_cog, d_sw])
        aa = np.vstack([a, a])
        c = np.empty_like(d)
        c[:, 0] = aa[:, 1] * d[:, 2] - aa[:, 2] * d[:, 1]
        c[:, 1] = aa[:, 2] * d[:, 0] - aa[:, 0] * d[:, 2]
        c[:, 2] = aa[:, 0] * d[:, 1] - aa[:, 1] * d[:, 0]
        return c[:N_JOINTS].T, (a * st[:, None]).T, c[N_JOINTS:].T, (a * s[:, None]).T

    def point_jacobian(self, fk: BipedFK, point_index: int) -> np.ndarray:
        """Translational Jacobian (3x10) of one mass point (0 trunk, 1..5 right links, 6..10 left)."""
        m, _ = self._masks[fk.stance]
        d = fk.mass_p_m[point_index][None, :] - fk.joint_o_m
        return (np.cross(fk.joint_a, d) * m[:, point_index][:, None]).T

    def inertia(self, q: np.ndarray, stance: int, with_rotors: bool = True) -> np.ndarray:
        """Joint-space inertia H = sum_k m_k J_k^T J_k of the mass points (stance sole fixed),
        plus the reflected motor and gear inertia of Table 2.2 on the diagonal."""
        fk = self.fk(q, stance)
        H = np.zeros((N_JOINTS, N_JOINTS))
        for k in range(11):
            J = self.point_jacobian(fk, k)
            H += self.masses_kg[k] * J.T @ J
        rot_kgm2 = self.params.reflected_inertia_kgm2 if with_rotors else 1e-9
        return H + rot_kgm2 * np.eye(N_JOINTS)


def nominal_posture(knee_rad: float = 0.6) -> np.ndarray:
    """Symmetric bent-knee posture: hip pitch = ankle pitch = knee/2 keeps the trunk and soles level."""
    q = np.zeros(N_JOINTS)
    for leg in (RIGHT, LEFT):
        q[leg * 5 + 1] = knee_rad / 2.0  # hip pitch: thigh forward, shank back, sole level
        q[leg * 5 + 2] = knee_rad
        q[leg * 5 + 3] = knee_rad / 2.0
    return q
