"""Two-arm grasp with task shifts (4.5.4, Tables 4.3, 4.4) on the plant fixture.

Arms: J = 0.00535 kg m^2 (Table 4.3), drive DOB 300 rad/s (Table 4.4).  A load (inertia
0.002 kg m^2, angular half-width 0.1 rad) sits between the arm tips; contacts 20 N.m/rad,
0.05 N.m.s/rad.  Timeline (the seed's 5/12/18 s compressed): 0.2-1.0 s the hand pinches
the arms onto the load (0.6 N.m each); 1.0 s inertia manipulation -> grasp holding 1.2
N.m (the seed's figure, 4.22); 1.3 s hand off; 1.6 s rigid coupling -> inertia
manipulation on [1, 1] (4.23); 2.0-2.5 s a 5 mN.m push on the load.
"""

import numpy as np
import pytest

from plant_fixture import HostLoop, Plant
from acceldrive.experiments.decentralized import TABLE_4_4, GraspTaskShift, grasp_experiment_set
from acceldrive.functions.matrices import SEED_T_4_21

K_C, C_C, W, J_L = 20.0, 0.05, 0.1, 0.002
DT = 1e-3


def test_grasp_task_shift_4_21_to_4_23():
    fs = grasp_experiment_set()
    shift = GraspTaskShift(fs)
    contact = np.zeros(2)

    def hand(t):
        return 0.6 * min(1.0, max(0.0, (t - 0.2) / 0.3)) if t < 1.3 else 0.0

    def forces(t, x, v):
        def c(pen, dpen):
            f = K_C * pen + C_C * dpen
            return f if pen > 0 and f > 0 else 0.0
        f1 = c(x[0] - (x[2] - W), v[0] - v[2])
        f2 = c((x[2] + W) - x[1], v[2] - v[1])
        contact[:] = (f1, f2)
        push = 0.005 if 2.0 <= t < 2.5 else 0.0
        return np.array([-f1 + hand(t), f2 - hand(t), f1 - f2 + push])

    p = Plant([TABLE_4_4.inertia_kgm2, TABLE_4_4.inertia_kgm2, J_L], [1, 1, 0], forces, friction=[0.01, 0.01, 0.0],
              g_dob_rad_s=TABLE_4_4.g_dob_rad_s, g_rfob_rad_s=TABLE_4_4.g_dob_rad_s, x0=[-W, W, 0.0])
    log = []
    mats = {}

    def ctrl(t, x, v, f):
        if shift.phase == 1 and t >= 1.0:
            mats[1] = fs.T
            shift.to_grasp(internal_force_Nm=1.2)
        elif shift.phase == 2 and t >= 1.6:
            mats[2] = fs.T
            shift.to_free_load()
        return fs.step(x, v, f, t, DT)

    HostLoop(p, ctrl, DT).run(3.0, lambda t, p, a: log.append((t, *contact, p.x[2], *p.x[:2])))
    mats[3] = fs.T
    log = np.array(log)
    for k in (1, 2, 3):
        assert np.array_equal(mats[k], SEED_T_4_21)  # (4.21), (4.22), (4.23) are the same matrix
    assert fs.selected == ["IM_sum", "grasp"]
    held = log[(log[:, 0] > 1.4) & (log[:, 0] < 3.0)]
    load_move = held[:, 3].max() - held[:, 3].min()
    f_int = held[:, 1:3].mean(axis=1)
    print(f"grasp: contact force after the hand left {f_int.min():.3f}..{f_int.max():.3f} N.m (command 1.2),"
          f" min single contact {held[:, 1:3].min():.3f} N.m, load moved {load_move * 1e3:.1f} mrad under the push,"
          f" changeover step {fs.stats.max_changeover_step:.2f} rad/s^2")
    assert f_int.mean() == pytest.approx(1.2, rel=0.1)  # internal force held at the command
    assert held[:, 1:3].min() > 0.6  # never let go: both contacts above half the command
    assert np.ptp(f_int) < 0.3 * 1.2  # almost constant while the load moves (Fig. 4-19)
    assert load_move > 0.05  # after 4.23 the load moves freely under a 5 mN.m push
