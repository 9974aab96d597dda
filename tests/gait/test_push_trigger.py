"""simwalk.PushTrigger without the simulator: the push detection on the IMU's roll rate, the share of the push the
stepping point takes within the feet's reach, and the retry while no foot is in the air (2.4.1).

The trigger is fed what run_sim_walk's control law gives it each host cycle (roll rate, divergent-component error,
reference); GaitLoop's own replanning step (GaitLoop.cycle: replan_at from ``replan_state``) is done here by hand,
on the walker of the default gait.
"""

import math

import numpy as np
import pytest

from acceldrive.gait.closedloop import GaitLoop
from acceldrive.gait.simwalk import PushTrigger, SimWalkOptions, StartedWalker
from acceldrive.gait.wholebody import WholeBodyController

DT = 1e-3


def _setup(threshold=0.13):
    opt = SimWalkOptions()
    p = opt.params
    sw = StartedWalker(p, 10, np.array([-0.09, 0.0, 0.6]), opt.t_stand_s, opt.t_shift_s, opt.t_ramp_s)
    loop = GaitLoop(sw, WholeBodyController(), 0.0)
    w = math.sqrt(9.81 / p.h_m)
    return sw, loop, PushTrigger(sw, loop, threshold, 0.01, w, DT, p.t_cycle_s), w


def _run(sw, loop, trig, t0, t1, rate, dxi):
    """Host cycles from t0 to t1: the trigger, then GaitLoop's replanning of the next cycle."""
    for i in range(int(round((t1 - t0) / DT))):
        t = t0 + i * DT
        if loop.replan_pending:
            c = sw.replan_at(t, *loop.replan_state)
            if c >= 0:
                loop.replans.append((t, c))
            loop.replan_pending, loop.replan_state = False, None
        trig.observe(t, rate(t), np.array([dxi(t), 0.0]), sw.sample(t).task, np.zeros(2))


def test_normal_roll_rate_changes_below_the_threshold_are_not_pushes():
    sw, loop, trig, _ = _setup()
    # 0.1 rad/s change over 10 ms, like the largest of normal walking (0.093 at landings)
    _run(sw, loop, trig, 6.0, 8.0, lambda t: 0.1 * math.sin(2 * math.pi * 1.6 * t), lambda t: 0.02 * math.sin(3 * t))
    assert trig.events == [] and not loop.replan_pending and loop.replans == []


@pytest.mark.parametrize("xi_push_m", [0.004, -0.012])
def test_a_push_in_single_support_moves_the_landing_foot_by_the_share_within_reach(xi_push_m):
    sw, loop, trig, _ = _setup()
    t_push = 9.5  # 0.2 s after the swing lifted off (the simulator's Fig. 2-15 push)
    before = sw.walker.footholds.copy()
    _run(sw, loop, trig, 9.4, 9.7, lambda t: -0.2 if t >= t_push else 0.0,
         lambda t: 0.003 + (xi_push_m if t >= t_push else 0.0))
    assert len(trig.events) == 1 and len(loop.replans) == 1
    e = trig.events[0]
    assert e.t_detect_s == pytest.approx(t_push, abs=1.5 * DT) and e.roll_rate_change_rad_s == pytest.approx(-0.2)
    assert e.t_replan_s == pytest.approx(t_push + 0.02, abs=2.5 * DT)  # settle 20 ms, replanned the next cycle
    assert e.xi_change_m == pytest.approx(xi_push_m, abs=1e-12)  # the push's change only, not the 3 mm before it
    p = sw.walker.p
    w_min = SimWalkOptions().params.width_min_m  # the walker's own limits (run_sim_walk raises it to the soles')
    assert e.width_nominal_m == pytest.approx(2 * p.half_width_m, abs=1e-9)
    assert w_min - 1e-9 <= e.width_m <= p.width_max_m + 1e-9 and 0.0 < e.share <= 1.0
    if e.share < 1.0:  # stepping alone asks beyond reach: the step goes to the limit on the asked side
        assert not w_min <= e.width_asked_m <= p.width_max_m
        assert e.width_m == pytest.approx(p.width_max_m if e.width_asked_m > e.width_nominal_m else w_min, abs=1e-6)
    moved = np.flatnonzero(np.abs(sw.walker.footholds[:, 0] - before[:, 0]) > 1e-9)
    k = moved[0]  # the landing foot in the air, then the footholds after it
    assert abs(sw.walker.footholds[k][0] - sw.walker.footholds[k - 1][0]) == pytest.approx(e.width_m, abs=2e-3)


def test_a_push_while_no_foot_is_in_the_air_is_replanned_when_one_lifts_off():
    sw, loop, trig, _ = _setup()
    t_ds = next(t for t in np.arange(9.5, 12.0, DT) if sw.sample(float(t)).double_support)
    t_push = float(t_ds) + 0.05  # both feet down: VspWalker.replan_at declines until a foot is in the air
    _run(sw, loop, trig, t_push - 0.05, t_push + 0.8, lambda t: 0.2 if t >= t_push else 0.0,
         lambda t: -0.01 if t >= t_push else 0.0)
    assert len(trig.events) == 1 and len(loop.replans) == 1
    e = trig.events[0]
    assert e.t_detect_s == pytest.approx(t_push, abs=1.5 * DT)
    assert e.t_replan_s > t_push + 0.1 and not sw.sample(e.t_replan_s).double_support
    # retried every cycle: the first cycle the walker takes it, i.e. right after the double support
    assert sw.sample(e.t_replan_s - 0.05).double_support
