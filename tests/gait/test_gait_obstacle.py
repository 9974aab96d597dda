"""Obstacle avoidance (thesis 2.58-2.65) with the spanner of Table 2.3."""

import math

import numpy as np
import pytest

from acceldrive.gait import InvalidParameter, NoWayPast
from acceldrive.gait.obstacle import (Cuboid, FootEdges, off_limits_for_crossing, orbital_margin_m,
                                      plan_footholds, stamp_area_m, stamp_strides, stepover_stride_m, swing_clears)
from acceldrive.gait.params import SpannerObstacle

FOOT = FootEdges.table_2_1()  # 0.24 m x 0.14 m sole (ASSUMED size), centre as representative point
H_F = SpannerObstacle().swing_height_m  # 0.08 m (2.5.4)
SAFETY = (0.02, 0.02)


def test_spanner_cuboid_and_off_limits_geometry():
    c = Cuboid.table_2_3()
    assert (c.x_max_m - c.x_min_m, c.y_max_m - c.y_min_m, c.z_max_m) == pytest.approx((0.17, 0.07, 0.006))
    assert c.y_min_m == pytest.approx(0.85)
    B = off_limits_for_crossing(c, FOOT, SAFETY, H_F)
    # (2.58, 2.59): lateral growth = safety 0.02 + half sole width 0.07
    assert B.x_max_m == pytest.approx(0.085 + 0.02 + 0.07) and B.x_min_m == pytest.approx(-0.175)
    # (2.62) for the crossing move itself, then (2.60, 2.61)
    move = B.y_max_m - B.y_min_m
    mo = move / 2 * (1 - math.cos(0.5 * math.acos(1 - 2 * 0.006 / 0.08)))
    assert B.orbital_m[1] == pytest.approx(mo, abs=1e-12)
    assert B.y_min_m == pytest.approx(0.85 - mo - 0.02 - 0.12, abs=1e-12)
    assert B.y_max_m == pytest.approx(0.92 + mo + 0.02 + 0.12, abs=1e-12)
    assert move == pytest.approx(0.3639, abs=1e-4)  # m: what a crossing foot must cover
    assert mo == pytest.approx(0.0069, abs=1e-4)


def test_orbital_margin_is_where_the_swing_sole_reaches_the_obstacle_height():
    move, az = 0.34, 0.006
    mo = orbital_margin_m(move, az, H_F)
    t = np.linspace(0, 1, 200001)
    x = move / 2 * (1 - np.cos(np.pi * t))
    z = H_F / 2 * (1 - np.cos(2 * np.pi * t))
    first = x[np.argmax(z >= az)]
    assert first == pytest.approx(mo, abs=1e-5)
    with pytest.raises(NoWayPast, match="too tall"):
        orbital_margin_m(move, 0.08, H_F)


def test_cuboid_from_points_is_the_smallest_axis_aligned_box():
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.1, 0.8, 0.0], [0.07, 0.9, 0.006], (500, 3))
    c = Cuboid.from_points(pts)
    assert c.x_min_m == pts[:, 0].min() and c.y_max_m == pts[:, 1].max() and c.z_max_m == pts[:, 2].max()
    with pytest.raises(InvalidParameter, match=r"\(N, 3\)"):
        Cuboid.from_points(np.zeros((4, 2)))


def test_stamp_area_and_strides_2_63_to_2_65():
    c = Cuboid.table_2_3()
    B = off_limits_for_crossing(c, FOOT, SAFETY, H_F)
    lo, hi = stamp_area_m(B, 0.40)
    assert hi == pytest.approx(B.y_min_m) and lo == pytest.approx(B.y_max_m - 0.40)
    with pytest.raises(NoWayPast, match="no stamp area"):
        stamp_area_m(B, 0.30)  # the off-limits area is 0.363 m deep
    # (2.64): least even number of equal strides <= w_max; [x] strictly below x
    assert stamp_strides(0.70, 0.0, 0.25) == pytest.approx((0.70 / 4, 4))
    assert stamp_strides(0.50, 0.0, 0.25) == pytest.approx((0.25, 2))  # x = 1 exactly: [1] = 0
    assert stamp_strides(0.51, 0.0, 0.25)[1] == 4
    assert stepover_stride_m(B, hi) == pytest.approx((B.y_max_m - B.y_min_m) / 2)


def _swings(plan, support, other):
    last = {support[0]: support[1:], other[0]: other[1:]}
    res = []
    for side, x, y in plan.footholds:
        res.append(swing_clears(plan_cuboid, FOOT, last[side], (x, y), H_F))
        last[side] = (x, y)
    return res


plan_cuboid = Cuboid.table_2_3()


def test_spanner_is_stepped_over_with_no_foot_touching_it():
    support, other = (1, 0.09, 0.0), (-1, -0.09, -0.1)
    p = plan_footholds(support, other, plan_cuboid, 0.10, 0.40, H_F, 0.09, FOOT, SAFETY, w_approach_m=0.12)
    assert p.mode == "step_over"
    assert p.inside_off_limits() == []
    clear = _swings(p, support, other)
    assert all(ok for ok, _ in clear)
    over = [cl for ok, cl in clear if cl != float("inf")]
    assert len(over) == 2 and min(over) > 0.010  # both feet pass over it, sole >= 10 mm above its top
    assert p.w_stamp_m <= 0.12 + 1e-12
    ys = [y for _, _, y in p.footholds]
    assert ys.count(pytest.approx(p.l_stamp_y_m)) == 2  # feet together on the stamp


def test_too_tall_obstacle_is_stepped_around():
    support, other = (1, 0.09, 0.0), (-1, -0.09, -0.1)
    box = Cuboid.centred(0.0, 0.9, 0.17, 0.07, 0.12)  # taller than the 0.08 m swing
    p = plan_footholds(support, other, box, 0.10, 0.40, H_F, 0.09, FOOT, SAFETY)
    assert p.mode == "step_aside" and "too tall" in p.messages[0]
    assert p.inside_off_limits() == []
    last = {1: (0.09, 0.0), -1: (-0.09, -0.1)}
    for side, x, y in p.footholds:  # no swing passes over the box's footprint
        ok, cl = swing_clears(box, FOOT, last[side], (x, y), H_F)
        assert ok and cl == float("inf")
        last[side] = (x, y)


def test_no_way_past_is_refused_with_a_reason():
    support, other = (1, 0.09, 0.0), (-1, -0.09, -0.1)
    wall = Cuboid.centred(0.0, 0.9, 3.0, 0.07, 0.5)  # 3 m wide and tall
    with pytest.raises(NoWayPast, match="sideways shift"):
        plan_footholds(support, other, wall, 0.10, 0.40, H_F, 0.09, FOOT, SAFETY)
    close = Cuboid.centred(0.0, 0.25, 0.17, 0.07, 0.5)  # tall and right in front
    with pytest.raises(NoWayPast, match="before the obstacle"):
        plan_footholds(support, other, close, 0.10, 0.40, H_F, 0.09, FOOT, SAFETY)


def test_clear_path_keeps_nominal_footholds():
    far = Cuboid.centred(1.0, 0.9, 0.1, 0.07, 0.02)  # well to the side
    p = plan_footholds((1, 0.09, 0.0), (-1, -0.09, -0.1), far, 0.10, 0.40, H_F, 0.09, FOOT, SAFETY)
    assert p.mode == "clear"
    assert all(abs(abs(x) - 0.09) < 1e-12 for _, x, _ in p.footholds)


def test_lift_then_move_orbital_margin_matches_the_sampled_swing():
    from acceldrive.gait.stepping import swing_tip

    move, az, T = 0.36, 0.006, 1.0
    assert orbital_margin_m(move, az, H_F, 0.0) == orbital_margin_m(move, az, H_F)  # the thesis's (2.62)
    for lift in (0.05, 0.08):  # the sole reaches 6 mm at 8.8 % of the swing: partly, then fully, vertical
        t = np.linspace(0.0, T, 20001)
        s = [swing_tip(x, np.zeros(2), np.array([0.0, move]), T, H_F, lift) for x in t]
        first = next(p.pos_m[1] for p in s if p.h_m >= az)  # horizontal move when the sole is at the box top
        assert first == pytest.approx(orbital_margin_m(move, az, H_F, lift / T), abs=2e-5)  # m
    assert orbital_margin_m(move, az, H_F, 0.1) == 0.0
    mid = swing_tip(0.05, np.zeros(2), np.array([0.0, move]), T, H_F, 0.1)  # lifting: vertical only
    assert np.allclose(mid.pos_m, 0.0) and np.allclose(mid.vel_m_s, 0.0) and mid.h_m > 0.0
    with pytest.raises(InvalidParameter, match="lift"):
        swing_tip(0.1, np.zeros(2), np.ones(2), T, H_F, 0.5)
