"""Three parallel-link manipulators with twin drives: the 18-joint function set of thesis 4.7.

Layers (4.38-4.50, ordering as in ``acceldrive.functions.matrices``):

    x_v = vT_r x_r            vT_r = blockdiag(vS_r blockdiag(H2, H2, H2)) x 3 arms      (4.47-4.49)
                              per arm [diff_1, diff_2, diff_3, sum_1, sum_2, sum_3]
    x_a = fk(x_v)             per arm [d, theta, z, sum_1, sum_2, sum_3];  aT_v = blockdiag(J_arm(diff), I_3)  (4.43-4.46)
    x_f = fT_a x_a            fT_a = blockdiag(T_d, T_theta, T_z, I_9) fS_a               (4.38-4.42)

Arm kinematics.  The seed's parallel-link model is in its reference [67], not in the seed;
we use a stand-in with the same structure (three virtual differential motors -> the arm
tip in cylindrical coordinates) so the layers, the pose-dependent Jacobian and the cycle
time are real:

    theta = p1,   d = D0 + L1 cos p2 + L2 cos(p2 + p3),   z = L1 sin p2 + L2 sin(p2 + p3)

with D0 = 0.10 m, L1 = 0.15 m, L2 = 0.15 m (J is singular at p3 = 0; the default pose
has p3 = 1.2 rad).

Functions (Table 4.5; priority in parentheses).  d modes: grasping (1) = sum row of T_d,
modes 2 and 3 (2, 3); z modes 3, 2 (pitching), 1 (up-down) with priorities 4, 5, 6;
theta modes 3, 2, 1 (rolling) with 7, 8, 9; velocity control of the nine virtual sum
motors (10..18).  Step 1: spring coupling (SC) on the grasping mode; Steps 2-4: grasp
(GR) on it; Step 3: SC on pitching; Step 4: SC on up-down; RC everywhere else.
Gains, Table 4.6 (acceleration dimension, virtual mass 1): K_p = 600, K_v = 70,
K_f = 8, G_dis = 30 rad/s (the RC observer), G_f = 15 rad/s (force filter of the grasp).
"""

from __future__ import annotations

import math

import numpy as np

from acceldrive.functions import FunctionSet, Grasp, Layer, Layers, RigidCoupling, SpringCoupling, VelocityControl
from acceldrive.functions.matrices import block_diag, parallel_link_fT_a, parallel_link_vT_r

__all__ = ["D0_M", "L1_M", "L2_M", "arm_forward", "arm_jacobian", "parallel_link_layers", "parallel_link_set", "DEFAULT_POSE"]

D0_M, L1_M, L2_M = 0.10, 0.15, 0.15
K_P, K_V, K_F, G_DIS, G_F = 600.0, 70.0, 8.0, 30.0, 15.0


def arm_forward(p: np.ndarray) -> np.ndarray:
    p1, p2, p3 = p
    return np.array([D0_M + L1_M * math.cos(p2) + L2_M * math.cos(p2 + p3), p1, L1_M * math.sin(p2) + L2_M * math.sin(p2 + p3)])


def arm_jacobian(p: np.ndarray) -> np.ndarray:
    _, p2, p3 = p
    s2, c2, s23, c23 = math.sin(p2), math.cos(p2), math.sin(p2 + p3), math.cos(p2 + p3)
    return np.array([[0.0, -L1_M * s2 - L2_M * s23, -L2_M * s23],
                     [1.0, 0.0, 0.0],
                     [0.0, L1_M * c2 + L2_M * c23, L2_M * c23]])


def _aT_v(x_v: np.ndarray) -> np.ndarray:
    return block_diag(*[block_diag(arm_jacobian(x_v[6 * k: 6 * k + 3]), np.eye(3)) for k in range(3)])


def _forward(x_v: np.ndarray) -> np.ndarray:
    return np.concatenate([np.concatenate([arm_forward(x_v[6 * k: 6 * k + 3]), x_v[6 * k + 3: 6 * k + 6]]) for k in range(3)])


def parallel_link_layers() -> Layers:
    return Layers(18, vT_r=parallel_link_vT_r(), aT_v=_aT_v, forward=_forward)


# real-motor pose giving virtual differential angles (0, 0.3, 1.2) rad and sums 0 on every arm
def _default_pose() -> np.ndarray:
    v = np.tile([0.0, 0.3, 1.2, 0.0, 0.0, 0.0], 3)
    return np.linalg.solve(parallel_link_vT_r(), v)


DEFAULT_POSE = _default_pose()


def parallel_link_set(step: int = 2, *, blend_s: float = 0.005, grasp_force_cmd: float = 1.0, extra: list | None = None) -> FunctionSet:
    """The 18 task functions of Table 4.5 for Step 1..4 on the 18 real motors (plus `extra`, e.g. limits)."""
    if step not in (1, 2, 3, 4):
        raise ValueError(f"parallel-link step must be 1..4 (Table 4.5), got {step}")
    fta = parallel_link_fT_a()
    kw = dict(layer=Layer.WORKSPACE, mass=1.0)
    # rows of fT_a: 0..2 d modes 1..3, 3..5 theta modes 1..3, 6..8 z modes 1..3, 9..17 sum motors
    spec = {0: ("d_grasp", 1), 1: ("d_mode2", 2), 2: ("d_mode3", 3), 8: ("z_mode3", 4), 7: ("z_pitch", 5), 6: ("z_updown", 6),
            5: ("theta_mode3", 7), 4: ("theta_mode2", 8), 3: ("theta_roll", 9)}
    funcs = []
    for row, (name, prio) in spec.items():
        t = fta[row]
        if row == 0:
            if step == 1:
                funcs.append(SpringCoupling(name, t, priority=prio, stiffness=K_P, damping=K_V, target=None, **kw))
            else:
                funcs.append(Grasp(name, t, priority=prio, force_gain=K_F, force_cmd=grasp_force_cmd, damping=K_V, **kw))
        elif (row == 7 and step == 3) or (row == 6 and step == 4):
            funcs.append(SpringCoupling(name, t, priority=prio, stiffness=K_P, damping=K_V, target=None, **kw))
        else:
            funcs.append(RigidCoupling(name, t, priority=prio, stiffness=K_P, damping=K_V, cutoff_rad_s=G_DIS, target=None, **kw))
    for k in range(9):
        funcs.append(VelocityControl(f"sum_vc{k + 1}", fta[9 + k], priority=10 + k, gain_1_s=K_V, **kw))
    funcs += list(extra or [])
    return FunctionSet(funcs, 18, layers=parallel_link_layers(), inertia_n=np.full(18, 1e-4), blend_s=blend_s, pose0=DEFAULT_POSE)
