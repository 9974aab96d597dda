"""Decentralized control of the seed's one-dimensional four-robot system (thesis 4.2-4.5, Table 4.2).

System (Fig. 4-1): robots 1..4 on one line; robots 1 and 2 grasp load 1, robots 3 and 4
grasp load 2; the pairs are coupled; an operator force acts on load 1 and is assisted.
Functions in the seed's priority order (4.4.3), rows of T (4.13-4.15):

    torque limits  TL_k  e_k                     priority 1..4   (4.34)
    velocity limits VL_k e_k, v_limit 2.0 m/s, active from 1.9 m/s (4.5.2)   5..8
    position limits PL_k e_k                     9..12
    grasp 1        [1, -1, 0, 0]                 13
    grasp 2        [0, 0, 1, -1]                 14
    rigid coupling [1, 1, -1, -1]                15   K_RC = 600, D_RC = 70 (Table 4.2)
    inertia manip. [1, 1, 1, 1]                  16   k_f = 1.0 (Table 4.2)

Virtual mass of every coordinate m = 2.0 kg (4.8, identical robots).  The transformation
matrices that result are the seed's (4.18) normal, (4.19) velocity limit on robot 1,
(4.20) robot 4 broken (torque limit 0) with robot 1 at its velocity limit; the
reconfiguration rules are in ``acceldrive.functions.functionset``.

Choices the seed leaves open (stated so they can be changed):
* grasp force command f_cmd = 2.0 N (the seed gives none; steady internal force
  k_f/(1+k_f) f_cmd = 1.0 N, i.e. 0.5 N per contact); grasp damping D_g = 60 N s/m
  (the seed's robots had mechanical friction; ours are ideal acceleration-controlled);
* the rigid coupling's observer cutoff is the DOB cutoff g = 100 rad/s (Table 4.2);
* torque (force) limit 40 N per robot; position limits +-100 m (the seed gives no track length).

Two-arm grasp task shift (4.5.4, Tables 4.3 and 4.4): two manipulators either side of a
load, angles in the same sense, so [1, 1] is the load's position and [1, -1] the squeeze:
t < t1 rigid coupling [1, 1] + inertia manipulation [1, -1] (4.21); at t1 the inertia manipulation is shifted to a grasp holding
the internal force of that moment (4.22); at t2 the rigid coupling is shifted to an
inertia manipulation (4.23).  K_RC = 15, D_RC = 1.2, g = 300 rad/s, k_f = 1.5 (Table 4.4).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acceldrive.functions import (
    FunctionSet,
    Grasp,
    InertiaManipulation,
    PositionLimit,
    RigidCoupling,
    TorqueLimit,
    VelocityLimit,
)

__all__ = ["Table42", "TABLE_4_2", "Table44", "TABLE_4_4", "conveying_set", "grasp_experiment_set", "GraspTaskShift"]


@dataclass(frozen=True)
class Table42:
    """Table 4.2, parameters of the control system in simulation."""

    m_robot_kg: float = 2.0
    m_load_kg: float = 0.5
    sampling_s: float = 1e-4
    g_dob_rad_s: float = 100.0
    k_rc_N_m: float = 600.0
    d_rc_N_s_m: float = 70.0
    k_f: float = 1.0
    v_limit_m_s: float = 2.0  # 4.5.2
    v_margin_m_s: float = 0.1  # 4.5.2: active from 1.9 m/s


TABLE_4_2 = Table42()


def conveying_set(
    p: Table42 = TABLE_4_2,
    *,
    grasp_force_cmd_N: float = 2.0,
    grasp_damping_N_s_m: float = 60.0,
    tau_max_N: float = 40.0,
    x_limit_m: float = 100.0,
    vl_gain_1_s: float = 200.0,
    blend_s: float = 0.005,
    limit_blend_s: float = 0.0,
) -> FunctionSet:
    """The four-robot conveying system of 4.4-4.5 with its performance limits."""
    m = p.m_robot_kg
    e = np.eye(4)
    funcs = []
    for k in range(4):
        funcs.append(TorqueLimit(f"TL{k + 1}", e[k], priority=1 + k, tau_max_Nm=tau_max_N, mass=m))
    for k in range(4):
        funcs.append(VelocityLimit(f"VL{k + 1}", e[k], priority=5 + k, v_limit=p.v_limit_m_s, margin=p.v_margin_m_s, gain_1_s=vl_gain_1_s, mass=m))
    for k in range(4):
        funcs.append(PositionLimit(f"PL{k + 1}", e[k], priority=9 + k, x_max=x_limit_m, x_min=-x_limit_m, stiffness=p.k_rc_N_m, damping=p.d_rc_N_s_m, mass=m))
    funcs.append(Grasp("grasp1", [1, -1, 0, 0], priority=13, force_gain=p.k_f, force_cmd=grasp_force_cmd_N, damping=grasp_damping_N_s_m, mass=m))
    funcs.append(Grasp("grasp2", [0, 0, 1, -1], priority=14, force_gain=p.k_f, force_cmd=grasp_force_cmd_N, damping=grasp_damping_N_s_m, mass=m))
    funcs.append(RigidCoupling("RC", [1, 1, -1, -1], priority=15, stiffness=p.k_rc_N_m, damping=p.d_rc_N_s_m, cutoff_rad_s=p.g_dob_rad_s, target=None, mass=m))
    funcs.append(InertiaManipulation("IM", [1, 1, 1, 1], priority=16, force_gain=p.k_f, mass=m))
    return FunctionSet(funcs, 4, inertia_n=[m] * 4, blend_s=blend_s, limit_blend_s=limit_blend_s)


@dataclass(frozen=True)
class Table44:
    """Tables 4.3 and 4.4 (the two-arm grasp experiment, 4.5.4)."""

    inertia_kgm2: float = 0.00535  # MOI at the reducer output shaft (Table 4.3)
    g_dob_rad_s: float = 300.0
    k_rc: float = 15.0
    d_rc: float = 1.2
    k_f: float = 1.5


TABLE_4_4 = Table44()


def grasp_experiment_set(p: Table44 = TABLE_4_4, *, blend_s: float = 0.01) -> FunctionSet:
    """Phase 1 of 4.5.4: rigid coupling on [1, 1] and inertia manipulation on [1, -1] (4.21)."""
    m = p.inertia_kgm2
    return FunctionSet(
        [
            RigidCoupling("RC", [1, 1], priority=1, stiffness=p.k_rc, damping=p.d_rc, cutoff_rad_s=p.g_dob_rad_s, target=None, mass=m),
            InertiaManipulation("IM", [1, -1], priority=2, force_gain=p.k_f, mass=m),
        ],
        2,
        inertia_n=[m, m],
        blend_s=blend_s,
    )


class GraspTaskShift:
    """The 4.5.4 sequence of task shifts on a set made by ``grasp_experiment_set``."""

    def __init__(self, fs: FunctionSet, p: Table44 = TABLE_4_4) -> None:
        self.fs = fs
        self.p = p
        self.phase = 1

    def to_grasp(self, internal_force_Nm: float | None = None) -> None:
        """(4.22): the inertia manipulation becomes a grasp.

        ``internal_force_Nm`` None holds the internal force measured at this moment (the seed's
        choice, about 1.2 N.m); a number asks that contact force on each side: with the row
        [1, -1], f = f_1 - f_2 = -2 F_c in steady state, so f_cmd = 2 F_c (1 + k_f) / k_f.
        """
        m = self.p.inertia_kgm2
        cmd = None if internal_force_Nm is None else 2.0 * internal_force_Nm * (1.0 + self.p.k_f) / self.p.k_f
        self.fs.replace_task("IM", Grasp("grasp", [1, -1], priority=2, force_gain=self.p.k_f, force_cmd=cmd, damping=2.0 * self.p.d_rc, mass=m))
        self.phase = 2

    def to_free_load(self) -> None:
        """(4.23): the rigid coupling becomes an inertia manipulation; the grasp stays."""
        m = self.p.inertia_kgm2
        self.fs.replace_task("RC", InertiaManipulation("IM_sum", [1, 1], priority=1, force_gain=self.p.k_f, mass=m))
        self.phase = 3
