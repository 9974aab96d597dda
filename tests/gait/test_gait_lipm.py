"""LIPM closed form and stepping points (thesis eq. 2.2-2.16) against numerical integration of 2.2."""

import math

import numpy as np
import pytest
from gait_helpers import rk4

from acceldrive.gait import InvalidParameter
from acceldrive.gait.lipm import (changeover, future_abs, lateral_step_period_s, lipm_acc, lipm_state,
                                  omega_rad_s, orbital_energy_J, stepping_point_convergent,
                                  stepping_point_for_position, stepping_point_for_velocity)
from acceldrive.gait.params import G_M_S2

H = 0.80  # pendulum height [m]


def test_closed_form_matches_integration_of_2_2():
    w2 = G_M_S2 / H
    r0, v0 = np.array([0.05, -0.12]), np.array([-0.2, 0.35])
    x = rk4(lambda t, s: np.concatenate([s[2:], w2 * s[:2]]), np.concatenate([r0, v0]), 1.5, 1e-4)
    r, v = lipm_state(r0, v0, 1.5, H)
    # within 1 micrometre and 1 micrometre/s after 1.5 s (growth e^{w t} = 180x)
    assert np.max(np.abs(r - x[:2])) < 1e-6
    assert np.max(np.abs(v - x[2:])) < 1e-6
    assert np.allclose(lipm_acc(r, H), w2 * r)


def test_orbital_energy_is_conserved_along_2_3():
    t = np.linspace(0.0, 2.0, 50)
    r, v = lipm_state(0.04, 0.3, t, H)
    e = orbital_energy_J(r, v, 38.4, H)
    assert np.ptp(e) < 1e-9 * max(1.0, abs(e[0]))


def test_changeover_2_5_to_2_9():
    ch = changeover(np.array([0.1, -0.05]), np.array([-0.3, 0.3]), 0.7, np.array([-0.1, 0.2]),
                    np.array([0.1, 0.35]), H)
    r, v = lipm_state(np.array([0.1, -0.05]), np.array([-0.3, 0.3]), 0.7, H)
    assert np.allclose(ch.r_minus_m, r) and np.allclose(ch.v_m_s, v)
    assert np.allclose(ch.x_ch_m, r + [-0.1, 0.2])  # (2.7)
    assert np.allclose(ch.r_plus_m, ch.x_ch_m - [0.1, 0.35])  # (2.8)


@pytest.mark.parametrize("tau", [0.4, 1.0, 1.7])
def test_stepping_point_for_position_satisfies_2_12(tau):
    x_ch, v_ch, x_n = np.array([0.02, 1.0]), np.array([-0.25, 0.4]), np.array([-0.05, 1.3])
    l = stepping_point_for_position(x_ch, v_ch, x_n, tau, H)
    x, _ = future_abs(x_ch, v_ch, l, tau, H)
    assert np.max(np.abs(x - x_n)) < 1e-12  # metres


def test_stepping_point_for_velocity_satisfies_2_13():
    x_ch, v_ch, v_n = np.array([0.0, 2.0]), np.array([0.3, 0.35]), np.array([-0.3, 0.30])
    l = stepping_point_for_velocity(x_ch, v_ch, v_n, 1.0, H)
    _, v = future_abs(x_ch, v_ch, l, 1.0, H)
    assert np.max(np.abs(v - v_n)) < 1e-12  # m/s


def test_printed_2_15_gives_the_opposite_velocity():
    """Documents the reading in lipm.py: the printed sign of x'_n in (2.15) yields -x'_n."""
    w, tau = omega_rad_s(H), 1.0
    x_ch, v_ch, v_n = 0.0, 0.3, 0.25
    em, ep = math.exp(-w * tau), math.exp(w * tau)
    l_printed = (-math.sqrt(H / G_M_S2) * (em + ep) * v_ch - 2 * math.sqrt(H / G_M_S2) * v_n) / (em - ep) + x_ch
    _, v = future_abs(x_ch, v_ch, l_printed, tau, H)
    assert v == pytest.approx(-v_n, abs=1e-12)


def test_convergent_stepping_point_meets_2_30_with_its_own_x_n():
    x_ch, v_ch, x_cmd, v_cmd, k = 0.03, 0.2, 0.0, -0.33, 4.0
    l = stepping_point_convergent(x_ch, v_ch, x_cmd, v_cmd, k, 1.0, H)
    x_n, v_n = future_abs(x_ch, v_ch, l, 1.0, H)
    assert v_n == pytest.approx(k * (x_cmd - x_n) + v_cmd, abs=1e-12)
    # k = 0 is (2.15)
    assert stepping_point_convergent(x_ch, v_ch, x_cmd, v_cmd, 0.0, 1.0, H) == pytest.approx(
        stepping_point_for_velocity(x_ch, v_ch, v_cmd, 1.0, H), abs=1e-15)


def test_lateral_period_2_16_is_the_return_time():
    w = omega_rad_s(H)
    b, T = 0.1, 0.9
    v = -w * b * math.tanh(w * T / 2)  # sway through the midline toward a foot at -b
    assert lateral_step_period_s(b, v, H) == pytest.approx(T, abs=1e-12)
    r, v_end = lipm_state(b, v, T, H)
    assert r == pytest.approx(b, abs=1e-12) and v_end == pytest.approx(-v, abs=1e-12)  # mirrored


def test_bad_input_is_refused_with_its_name():
    with pytest.raises(InvalidParameter, match="pendulum height"):
        lipm_state(0.0, 0.1, 1.0, -0.5)
    with pytest.raises(InvalidParameter, match="tau_s"):
        stepping_point_for_velocity(0.0, 0.1, 0.1, 0.0, H)
    with pytest.raises(InvalidParameter, match="not a sway"):
        lateral_step_period_s(0.1, 0.5, H)  # moving away from the foot: never returns
    with pytest.raises(InvalidParameter, match="finite"):
        changeover(0.0, 0.1, float("nan"), 0.0, 0.0, H)
