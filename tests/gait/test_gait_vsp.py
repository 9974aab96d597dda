"""Virtual supporting point (thesis 2.17-2.29) and continuous-acceleration planning (2.53-2.55)."""

import numpy as np
import pytest
from gait_helpers import rk4

from acceldrive.gait import InvalidParameter
from acceldrive.gait.params import G_M_S2
from acceldrive.gait.vsp import (cog_stable_interval_m, steady_lateral_apex_m, steady_sagittal_mid_velocity_m_s,
                                 vsp_cycle_coeffs, vsp_cycle_state, vsp_delta_convergent, vsp_delta_for_velocity,
                                 vsp_depth_interval_m, zmp_relative_m)

HG, D = 0.53, 0.27
TS, TD = 1.0, 1.0


def test_zmp_is_where_the_pendulum_line_crosses_the_ground():
    # line from the VSP (0, -d) to the COG (r, h_g) crosses z = 0 at r d/(h_g + d)
    for d in (0.27, -0.2):
        r = 0.08
        s = (0.0 - (-d)) / (HG - (-d))
        assert zmp_relative_m(r, HG, d) == pytest.approx(s * r, abs=1e-15)


@pytest.mark.parametrize("d", [0.27, 0.05, -0.15])
def test_cog_stable_area_2_18_to_2_21_is_the_preimage_of_the_zmp_limits(d):
    zmin, zmax = -0.04, 0.07
    lo, hi = cog_stable_interval_m(HG, d, zmin, zmax)
    r = np.linspace(-1.0, 1.0, 200001)
    z = zmp_relative_m(r, HG, d)
    ok = r[(z >= zmin) & (z <= zmax)]
    assert ok.min() == pytest.approx(lo, abs=2e-5) and ok.max() == pytest.approx(hi, abs=2e-5)


def test_vsp_depth_interval_2_22_to_2_29_against_a_grid():
    cases = [(-0.09, 0.11, -0.06, 0.06), (0.02, 0.3, -0.05, 0.08), (-0.3, -0.1, -0.08, 0.02)]
    d_grid = np.linspace(-0.5, 3.0, 70001)
    for rmin, rmax, zmin, zmax in cases:
        lo, hi = vsp_depth_interval_m(HG, rmin, rmax, zmin, zmax)
        dd = d_grid[HG + d_grid > 0]
        c = dd / (HG + dd)
        ok = np.all([(c * r >= zmin - 1e-12) & (c * r <= zmax + 1e-12) for r in (rmin, rmax)], axis=0)
        good = dd[ok]
        assert good.min() == pytest.approx(max(lo, dd.min()), abs=1e-4)
        assert good.max() == pytest.approx(min(hi, 3.0), abs=1e-4)
    with pytest.raises(InvalidParameter, match="no VSP depth"):
        vsp_depth_interval_m(HG, 0.1, 0.3, 0.01, 0.02)  # needs Z/r >= 0.1 and <= 0.067 at once


def _ode(delta):
    w2 = G_M_S2 / (HG + D)

    def u(t):
        return delta * np.clip((t - TS / 2) / TD, 0.0, 1.0)

    return lambda t, s: np.array([s[1], w2 * (s[0] - u(t))])


@pytest.mark.parametrize("t_end", [0.3, 0.5, 1.2, 1.5, 2.0])
def test_2_53_to_2_55_match_integration_with_the_moving_vsp(t_end):
    r0, v0, delta = 0.01, 0.05, 0.1
    x = rk4(_ode(delta), [r0, v0], t_end, 1e-4)
    r, v, a, u = vsp_cycle_state(r0, v0, delta, TS, TD, HG + D, t_end)
    assert abs(r - x[0]) < 1e-7 and abs(v - x[1]) < 1e-7  # m, m/s


def test_acceleration_is_continuous_through_double_support():
    r0, v0, delta = -0.01, 0.0, -0.2
    eps = 1e-9
    for tb in (TS / 2, TS / 2 + TD):
        a_lo = vsp_cycle_state(r0, v0, delta, TS, TD, HG + D, tb - eps)[2]
        a_hi = vsp_cycle_state(r0, v0, delta, TS, TD, HG + D, tb + eps)[2]
        assert abs(a_hi - a_lo) < 1e-6  # m/s^2: no jump (the classic changeover jumps by w^2 |delta|)
    w2 = G_M_S2 / (HG + D)
    assert w2 * 0.2 > 2.0  # what a discrete changeover of 0.2 m would jump by, for scale


def test_steady_gaits_are_periodic():
    c = vsp_cycle_coeffs(TS, TD, HG + D)
    v_mid = steady_sagittal_mid_velocity_m_s(0.1, c)
    r, v, _, _ = vsp_cycle_state(0.0, v_mid, 0.1, TS, TD, HG + D, TS + TD)
    assert r - 0.1 == pytest.approx(0.0, abs=1e-12) and v == pytest.approx(v_mid, abs=1e-12)
    apex = steady_lateral_apex_m(-0.2, c)
    r, v, _, _ = vsp_cycle_state(apex, 0.0, -0.2, TS, TD, HG + D, TS + TD)
    assert r - (-0.2) == pytest.approx(-apex, abs=1e-12) and v == pytest.approx(0.0, abs=1e-12)


def test_vsp_delta_solvers_hit_their_targets():
    c = vsp_cycle_coeffs(TS, TD, HG + D)
    d = vsp_delta_for_velocity(0.01, 0.03, 0.02, c)
    assert vsp_cycle_state(0.01, 0.03, d, TS, TD, HG + D, TS + TD)[1] == pytest.approx(0.02, abs=1e-12)
    k, x_vsp, x_cmd, v_cmd = 0.5, 1.0, 1.12, 0.017
    d = vsp_delta_convergent(0.0, 0.02, x_vsp, x_cmd, v_cmd, k, c)
    r, v, _, _ = vsp_cycle_state(0.0, 0.02, d, TS, TD, HG + D, TS + TD)
    assert v == pytest.approx(k * (x_cmd - (x_vsp + r)) + v_cmd, abs=1e-12)


def test_vsp_bad_input():
    with pytest.raises(InvalidParameter, match="above the COG"):
        zmp_relative_m(0.1, 0.5, -0.6)
    with pytest.raises(InvalidParameter, match="double support"):
        vsp_cycle_coeffs(1.0, 0.0, 0.8)
