"""Walking scenarios of the thesis assembled from the planner modules.

* :func:`spanner_walk`: section 2.5.4 -- the spanner of Table 2.3 lies 0.85 m ahead, its
  cuboid is announced at t = 8.0 s; from the footholds already committed then (the support
  foot and the foot in mid-swing), :func:`~acceldrive.gait.obstacle.plan_footholds` gives the
  stamp approach (2.64), the feet-together stamp and the crossing (2.65); the COG plan for
  that foothold sequence is the bounded VSP solution of
  :meth:`~acceldrive.gait.walker.VspWalker.from_footholds`.
* :func:`tall_box_walk`: the same cuboid footprint but too tall to step over: stepping aside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acceldrive.gait.obstacle import Cuboid, FootEdges, FootholdPlan, plan_footholds
from acceldrive.gait.params import SpannerObstacle
from acceldrive.gait.walker import VspWalker, WalkParams


@dataclass
class SpannerWalk:
    walker: VspWalker
    plan: FootholdPlan
    cuboid: Cuboid
    foot: FootEdges
    first_planned: int  # index of the first foothold chosen after the announcement


def spanner_walk(params: WalkParams | None = None, t_announce_s: float | None = None,
                 w_max_m: float = 0.40, w_approach_m: float = 0.12,
                 safety_m: tuple[float, float] = (0.02, 0.02)) -> SpannerWalk:
    """The 2.5.4 scenario on the 3-D walker (both feet's lanes cross the 0.17 m wide cuboid)."""
    # COG lowered to 0.46 m (VSP depth 0.34 m keeps h = 0.80 m): with the default 0.53 m the
    # 0.343 m crossing step brings the knees near straight and the whole-body references saturate
    p = params or WalkParams(h_g_m=0.46, vsp_depth_m=0.34, swing_height_m=SpannerObstacle().swing_height_m,
                             stride_max_m=w_max_m)
    sp = SpannerObstacle()
    t_a = sp.announced_at_s if t_announce_s is None else t_announce_s
    cuboid = Cuboid.table_2_3()
    foot = FootEdges.table_2_1()
    nominal = VspWalker(p, n_cycles=int(math.ceil(t_a / p.t_cycle_s)) + 2)
    c = int(math.floor(t_a / p.t_cycle_s))  # cycle running at the announcement
    # committed: F[c+1] (support at mid single support) and F[c+2] (in mid-swing); F[c+3] is next
    k_next = c + 3
    Fc = nominal.footholds[:k_next]
    sup = (1 if (k_next - 1) % 2 == 0 else -1, float(Fc[-1][0]), float(Fc[-1][1]))
    oth = (-sup[0], float(Fc[-2][0]), float(Fc[-2][1]))
    plan = plan_footholds(sup, oth, cuboid, p.stride_m, w_max_m, p.swing_height_m, p.half_width_m, foot,
                          safety_m, w_approach_m=w_approach_m)
    F = np.vstack([Fc, np.array([[x, y] for _, x, y in plan.footholds])])
    walker = VspWalker.from_footholds(F, p)
    return SpannerWalk(walker, plan, cuboid, foot, k_next)


def tall_box_walk(params: WalkParams | None = None, t_announce_s: float = 8.0, box_y_m: float = 1.5,
                  box_height_m: float = 0.12, w_max_m: float = 0.40,
                  safety_m: tuple[float, float] = (0.02, 0.02)) -> SpannerWalk:
    """A box as wide as the spanner's cuboid but 0.12 m tall (above the 0.08 m swing height),
    centred ``box_y_m`` ahead and announced at ``t_announce_s``: the plan steps aside
    (the walking line moves sideways until both feet's lanes clear the off-limits area)."""
    p = params or WalkParams(h_g_m=0.46, vsp_depth_m=0.34, swing_height_m=SpannerObstacle().swing_height_m)
    sp = SpannerObstacle()
    cuboid = Cuboid.centred(0.0, box_y_m, sp.cuboid_width_m, sp.cuboid_depth_m, box_height_m)
    foot = FootEdges.table_2_1()
    c = int(math.floor(t_announce_s / p.t_cycle_s))
    k_next = c + 3
    Fc = VspWalker(p, n_cycles=c + 2).footholds[:k_next]
    sup = (1 if (k_next - 1) % 2 == 0 else -1, float(Fc[-1][0]), float(Fc[-1][1]))
    oth = (-sup[0], float(Fc[-2][0]), float(Fc[-2][1]))
    plan = plan_footholds(sup, oth, cuboid, p.stride_m, w_max_m, p.swing_height_m, p.half_width_m, foot, safety_m,
                          width_max_m=p.width_max_m)
    F = np.vstack([Fc, np.array([[x, y] for _, x, y in plan.footholds])])
    return SpannerWalk(VspWalker.from_footholds(F, p), plan, cuboid, foot, k_next)
