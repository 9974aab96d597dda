"""Fall prediction from the virtual energy (thesis 2.47-2.52) against the simulated lateral LIPM,
with the shove of Fig. 2-15 (2 N s at t = 9.5 s on the 38.4 kg robot of Table 2.2)."""

import dataclasses

import pytest

from acceldrive.gait import InvalidParameter
from acceldrive.gait.recovery import (LateralGait, largest_survivable_impulse_Ns, predicted_impulse_limit_Ns,
                                      simulate_lateral_shove)

GAIT = LateralGait()  # 38.4 kg, h = 0.8 m, T = 1.0 s, T_m = 0.6 s, r_max = 0.25 m, k_tr = 4
PURE = dataclasses.replace(GAIT, min_width_m=-1.0, k_tr_1_s=2.0)  # the pendulum alone: legs may cross


def test_fig_2_15_shove_is_recovered_within_three_steps():
    r = simulate_lateral_shove(GAIT, 2.0, t_impulse_s=9.5)
    assert r.survived and r.fall_predicted_at_s is None
    assert r.predicted_survive and r.energy_after_J < r.e_max_J  # (2.50) before anything happens
    assert r.steps_to_recover is not None and r.steps_to_recover <= 3  # within 5 mm and 10 mm/s
    assert r.max_abs_r_m < GAIT.r_max_m
    # the stepping point was modified: the first step after the shove is wider than nominal
    i = next(k for k, t in enumerate(r.changeover_times_s) if t > 9.5)
    assert abs(r.footholds_m[i]) > GAIT.half_width_m + 0.05


def test_unperturbed_walk_keeps_the_nominal_footholds():
    r = simulate_lateral_shove(GAIT, 0.0, t_end_s=12.0)
    assert r.survived
    assert max(abs(abs(f) - GAIT.half_width_m) for f in r.footholds_m) < 1e-9


def test_impulse_limit_2_52_matches_the_simulated_pendulum():
    j_pred = predicted_impulse_limit_Ns(PURE)
    j_over = largest_survivable_impulse_Ns(PURE, toward_swing_side=False, t_end_s=16.0, iters=14)
    j_swing = largest_survivable_impulse_Ns(PURE, toward_swing_side=True, t_end_s=16.0, iters=14)
    assert j_pred == pytest.approx(27.1, abs=0.2)  # N s at the 9.5 s state
    assert j_over == pytest.approx(j_pred, rel=0.12)  # both directions within 12 % (the fixed
    assert j_swing == pytest.approx(j_pred, rel=0.12)  # step timing T_m is what (2.52) ignores)


@pytest.mark.parametrize("toward_swing", [True, False])
def test_fall_is_predicted_before_it_happens(toward_swing):
    j_pred = predicted_impulse_limit_Ns(PURE)
    safe = simulate_lateral_shove(PURE, 0.8 * j_pred, toward_swing_side=toward_swing, t_end_s=16.0)
    assert safe.survived and safe.predicted_survive
    bad = simulate_lateral_shove(PURE, 1.2 * j_pred, toward_swing_side=toward_swing, t_end_s=16.0)
    assert not bad.survived and not bad.predicted_survive  # (2.50) right after the impulse
    assert bad.fall_predicted_at_s is not None and bad.fall_time_s - bad.fall_predicted_at_s > 0.3  # seconds ahead


def test_with_and_without_stepping_point_modification():
    """Documents the limits: without leg crossing the 2.52 bound is optimistic; the ankle-only
    baseline (ZMP within the sole, footholds fixed) is a different strategy."""
    j_pred = predicted_impulse_limit_Ns(GAIT)
    j_step = largest_survivable_impulse_Ns(GAIT, t_end_s=16.0, iters=14)
    j_ankle = largest_survivable_impulse_Ns(GAIT, modify_steps=False, t_end_s=16.0, iters=14)
    assert 2.0 < j_step < j_pred
    assert 2.0 < j_ankle < j_pred
    assert simulate_lateral_shove(GAIT, 2.0, modify_steps=False).survived


def test_bad_shove_input():
    with pytest.raises(InvalidParameter, match="impulse_Ns"):
        simulate_lateral_shove(GAIT, -1.0)
    with pytest.raises(InvalidParameter, match="T_m_s"):
        simulate_lateral_shove(dataclasses.replace(GAIT, T_m_s=1.5), 1.0)
