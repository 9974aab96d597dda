"""Stepping-point control: (2.30) convergence, swing legs (2.31-2.32, 2.56-2.57), limits (2.33-2.46)."""

import math

import numpy as np
import pytest

from acceldrive.gait import InvalidParameter, SpeedBeyondLimit
from acceldrive.gait.biped import RIGHT, BipedModel, nominal_posture
from acceldrive.gait.lipm import lipm_state, omega_rad_s
from acceldrive.gait.stepping import (ManipulableLimits, StepPlanner, check_speed_request, convergent_velocity_m_s,
                                      k_range, swing_tip, swing_tip_cycle, velocity_ratio_per_step, zmp_in_area)

H, T, M = 0.80, 1.0, 38.4


def test_swing_2_31_2_32_lifts_and_lands_with_zero_velocity():
    lp, lc = np.array([0.1, -0.1]), np.array([0.12, 0.15])
    s0, s1, sm = swing_tip(0.0, lp, lc, T, 0.08), swing_tip(T, lp, lc, T, 0.08), swing_tip(T / 2, lp, lc, T, 0.08)
    assert np.allclose(s0.pos_m, lp) and np.allclose(s1.pos_m, lc)
    assert np.allclose(s0.vel_m_s, 0) and np.allclose(s1.vel_m_s, 0)
    assert s0.h_m == pytest.approx(0) and s1.h_m == pytest.approx(0, abs=1e-15) and sm.h_m == pytest.approx(0.08)
    assert s0.hd_m_s == pytest.approx(0) and s1.hd_m_s == pytest.approx(0, abs=1e-15)


def test_swing_2_56_2_57_is_continuous_over_the_cycle():
    F = [np.array([0.1, -0.1]), np.array([-0.1, 0.0]), np.array([0.1, 0.1]), np.array([-0.1, 0.2])]
    ts, td = 1.0, 1.0
    for tb in (ts / 2, ts / 2 + td):
        a = swing_tip_cycle(tb - 1e-9, F[0], F[2], F[1], F[3], ts, td, 0.08)
        b = swing_tip_cycle(tb + 1e-9, F[0], F[2], F[1], F[3], ts, td, 0.08)
        # the landing foot reaches l(i) with zero velocity; the next swing starts at l(i-1) from rest
        assert np.allclose(a.vel_m_s, 0, atol=1e-7) and np.allclose(b.vel_m_s, 0, atol=1e-7)
        assert a.h_m == pytest.approx(0, abs=1e-12) and b.h_m == pytest.approx(0, abs=1e-12)
    mid = swing_tip_cycle(0.0, F[0], F[2], F[1], F[3], ts, td, 0.08)
    assert np.allclose(mid.pos_m, (F[0] + F[2]) / 2) and mid.h_m == pytest.approx(0.08)


def _lateral_walk(planner, v0_error_m_s, steps, b=0.1):
    """Changeover-to-changeover lateral walk; returns |x_ch| and |v| - v_s per step."""
    w = omega_rad_s(H)
    vs = w * b * math.tanh(w * T / 2)
    foot, side, x, v = -b, -1.0, 0.0, -vs - v0_error_m_s
    out = []
    for _ in range(steps):
        d = planner.decide(x - foot, v, foot, 0.0, 0.0, vs * side)
        foot, side = float(d.l_ch_m), -side
        r, v = lipm_state(x - foot, v, T, H)
        x = float(r + foot)
        v = float(v)
        out.append((abs(x), abs(v) - vs))
    return out


def test_stepping_point_converges_to_desired_velocity_within_3_steps_at_k_tr_4():
    lim = ManipulableLimits.from_reach(0.25, 0.6, M, H)
    out = _lateral_walk(StepPlanner(H, T, lim, 4.0), 0.10, 6)  # 0.1 m/s lateral velocity error
    x3, dv3 = out[2]
    assert x3 < 0.002 and abs(dv3) < 0.005  # within 2 mm and 5 mm/s after 3 steps
    out0 = _lateral_walk(StepPlanner(H, T, lim, 0.0), 0.10, 6)  # (2.15) alone: velocity only
    assert abs(out0[0][1]) < 1e-9 and out0[5][0] > 0.01  # velocity met, position offset stays (> 1 cm)


def test_sagittal_speed_change_by_2_15():
    lim = ManipulableLimits.from_reach(0.30, 0.6, M, H)
    pl = StepPlanner(H, T, lim, 0.0)
    # 0.2 m/s at the changeover, command 0.3 m/s one step later
    d = pl.decide(0.0, 0.2, 0.0, 0.0, 0.0, 0.3)
    _, v = lipm_state(0.0 - d.l_ch_m, 0.2, T, H)
    assert float(v) == pytest.approx(0.3, abs=1e-12) and not d.degraded


def test_stepping_point_beyond_reach_is_degraded_and_reported():
    lim = ManipulableLimits.from_reach(0.10, 0.6, M, H)
    d = StepPlanner(H, T, lim, 4.0).decide(0.0, 0.9, 0.0, 0.0, 0.0, 0.1)  # much too fast
    assert d.degraded and "limited by the reach" in d.message
    assert d.fall_predicted and "fall predicted" in d.message


def test_limits_from_torque_on_the_table_2_1_model():
    m = BipedModel()
    q = nominal_posture(1.0)
    jc, _, jp, _ = m.jacobians(m.fk(q, RIGHT))
    lim = ManipulableLimits.from_torque(jc, jp, m.inertia(q, RIGHT), m.params.tau_continuous_Nm, T, M, H)
    # the COG limit binds (2.39, 2.40) and is the orbit of (2.41) with T_m = T
    assert np.allclose(lim.t_m_s, T, atol=1e-9)
    ref = ManipulableLimits.from_reach(lim.r_max_m, T, M, H)
    assert np.allclose(ref.v_max_m_s, lim.v_max_m_s, rtol=1e-12)
    assert np.all((lim.r_max_m > 0.05) & (lim.r_max_m < 0.5))  # metres, 20.1 N m per joint
    assert np.all(lim.e_max_J > 0.0)


def test_k_rule_2_43_to_2_46():
    r_max, v_max = 0.15, 0.6
    lo, hi = k_range(r_max, v_max, H)
    w = omega_rad_s(H)
    for k in (1.2, 0.5 * (lo + hi)):
        ratio = velocity_ratio_per_step(k, r_max, v_max, H)
        # simulate: r0 = -k v0/v_max r_max behind ... symmetric step of period T_m from 2.41
        tm = -math.log((-r_max + v_max / w) / (r_max + v_max / w)) / w
        v0 = 0.3
        r0 = -k * v0 / v_max * r_max
        _, v1 = lipm_state(r0, v0, tm, H)
        assert float(v1) / v0 == pytest.approx(ratio, rel=1e-9)
        assert abs(ratio) < 1.0  # inside (2.46) the velocity decays
    assert abs(velocity_ratio_per_step(hi * 1.05, r_max, v_max, H)) > 1.0 or velocity_ratio_per_step(
        hi * 1.05, r_max, v_max, H) < -1.0


def test_speed_request_beyond_the_manipulable_limit_is_refused():
    lim = ManipulableLimits.from_reach([0.16, 0.15], T, M, H)
    check_speed_request([0.0, 0.3], lim)
    with pytest.raises(SpeedBeyondLimit, match="axis y"):
        check_speed_request([0.0, 0.9], lim)


def test_zmp_trigger_and_bad_gain():
    assert zmp_in_area([0.01, 0.0], [-0.06, -0.11], [0.06, 0.11])
    assert not zmp_in_area([0.07, 0.0], [-0.06, -0.11], [0.06, 0.11])
    with pytest.raises(InvalidParameter, match="k_tr"):
        convergent_velocity_m_s(0.0, 0.0, 0.0, -1.0)
