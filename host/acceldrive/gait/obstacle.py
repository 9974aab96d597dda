"""Stepping points for obstacle avoidance (thesis 2.5.2, 2.5.3, eq. 2.58-2.65, Table 2.3).

Model.  The obstacle is the smallest cuboid with edges parallel to the lateral direction
that contains it (Fig. 2-19): A = [A_x^min, A_x^max] x [A_y^min, A_y^max] x [0, A_z^max].
Its footprint is grown into the off-limits area B for the representative point of the foot
(the sole centre, 2.2.2):

    (2.58)  B_x^max = A_x^max + M_x^o + M_x^s + F_l      (2.59)  B_x^min = A_x^min - M_x^o - M_x^s - F_r
    (2.60)  B_y^max = A_y^max + M_y^o + M_y^s + F_h      (2.61)  B_y^min = A_y^min - M_y^o - M_y^s - F_t
    (2.62)  M^o = (l_{n+2} - l_n)/2 (1 - cos(1/2 acos(1 - 2 A_z^max / h_f)))

F = distance from the sole's edges to its centre (left, right, heel, toe), M^s the safety
margin, M^o the orbital margin: with (2.56, 2.57) the swing sole has moved M^o horizontally
when it has risen to A_z^max (and symmetrically before landing).  A_z^max >= h_f means the
sole never clears the obstacle: too tall to step over, so the plan steps aside.

Stamp area and strides (Fig. 2-22):

    (2.63)  B_y^max - w_max <= l_stamp,y <= B_y^min
    (2.64)  w_stamp = (l_stamp,y - l_n,y) / (2([(l_stamp,y - l_n,y)/(2 w_max)] + 1))
    (2.65)  w_stepover = (B_y^max - l_stamp,y) / 2

How they are read (the printed formulas mix two meanings of "stride"; this is the one
reading under which all of them hold together):
* "stamping point" is read literally as stamping on the spot: both feet come together on
  l_stamp, then each foot in turn swings from l_stamp over the obstacle to B_y^max, so
  each crossing foot moves 2 w_stepover = B_y^max - l_stamp and the VSP moves w_stepover
  per step (2.65); (2.63) bounds that crossing move by w_max.
* w in (2.64) is the advance of consecutive stepping points, and [x] is "the maximum
  integer smaller than x" taken strictly, i.e. ceil(x) - 1, so 2([x] + 1) = 2 ceil(x) is
  the least even number of equal strides <= w_max that ends on the stamp; the last of
  them brings the trailing foot alongside.
* l_stamp is taken at the top of the stamp area, B_y^min ("step just in front of the
  obstacle and step it over with the least stride").
* M^o depends on the crossing move, which depends on B: the two are iterated to a fixed
  point (it converges in a few passes since M^o < crossing/2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from acceldrive.gait.errors import InvalidParameter, NoWayPast, require_finite, require_positive
from acceldrive.gait.params import Biped3DParams, SpannerObstacle


@dataclass(frozen=True)
class Cuboid:
    """Axis-aligned cuboid standing on the ground [m] (A of 2.58-2.62)."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    z_max_m: float

    def __post_init__(self) -> None:
        for n in ("x_min_m", "x_max_m", "y_min_m", "y_max_m", "z_max_m"):
            require_finite(n, getattr(self, n))
        if not (self.x_min_m <= self.x_max_m and self.y_min_m <= self.y_max_m and self.z_max_m >= 0.0):
            raise InvalidParameter(f"cuboid bounds out of order or negative height: {self}")

    @classmethod
    def from_points(cls, points_m: np.ndarray) -> "Cuboid":
        """Smallest cuboid with edges parallel to the lateral axis containing the points (N, 3) (Fig. 2-19)."""
        p = np.asarray(points_m, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
            raise InvalidParameter(f"obstacle points must be an (N, 3) array, got shape {p.shape}")
        return cls(float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max()),
                   float(max(p[:, 2].max(), 0.0)))

    @classmethod
    def centred(cls, x_m: float, y_m: float, width_x_m: float, depth_y_m: float, height_m: float) -> "Cuboid":
        return cls(x_m - width_x_m / 2.0, x_m + width_x_m / 2.0, y_m - depth_y_m / 2.0, y_m + depth_y_m / 2.0, height_m)

    @classmethod
    def table_2_3(cls, x_m: float = 0.0, near_face_y_m: float | None = None) -> "Cuboid":
        """The spanner's cuboid of Table 2.3, 0.85 m ahead (its near face) unless told otherwise."""
        s = SpannerObstacle()
        y0 = s.distance_ahead_m if near_face_y_m is None else near_face_y_m
        return cls(x_m - s.cuboid_width_m / 2.0, x_m + s.cuboid_width_m / 2.0, y0, y0 + s.cuboid_depth_m,
                   s.cuboid_height_m)


@dataclass(frozen=True)
class FootEdges:
    """F of (2.58-2.61): sole edge distances from the representative point (sole centre) [m]."""

    left_m: float
    right_m: float
    heel_m: float
    toe_m: float

    @classmethod
    def from_sole(cls, length_m: float, width_m: float) -> "FootEdges":
        return cls(width_m / 2.0, width_m / 2.0, length_m / 2.0, length_m / 2.0)

    @classmethod
    def table_2_1(cls) -> "FootEdges":
        p = Biped3DParams()
        return cls.from_sole(p.sole_length_m, p.sole_width_m)


@dataclass(frozen=True)
class OffLimits:
    """B of (2.58-2.61) and the margins it was built from [m]."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float
    orbital_m: tuple[float, float]
    safety_m: tuple[float, float]

    def contains(self, x_m: float, y_m: float) -> bool:
        """A stepping point strictly inside B risks a collision (2.5.2)."""
        return self.x_min_m < x_m < self.x_max_m and self.y_min_m < y_m < self.y_max_m


def orbital_margin_m(foot_move_m: float, z_max_m: float, h_f_m: float, lift_frac: float = 0.0) -> float:
    """(2.62) for one axis: horizontal move of the swing sole before it has risen to z_max.
    Raises NoWayPast if the obstacle is not lower than the swing height h_f.

    ``lift_frac`` = lift_s / swing time of stepping.swing_tip's lift then move (0: the thesis's
    profile): the sole reaches z_max at the fraction phi = acos(1 - 2 z_max/h_f) / (2 pi) of the swing
    and the horizontal cosine runs over [lift_frac, 1 - lift_frac], so the margin is
    move/2 (1 - cos(pi (phi - lift_frac) / (1 - 2 lift_frac))), 0 when phi <= lift_frac; (2.62) at 0."""
    require_positive("swing height h_f_m", h_f_m, "m")
    if not 0.0 <= lift_frac < 0.5:
        raise InvalidParameter(f"lift_frac must be in [0, 0.5), got {lift_frac}")
    if not z_max_m < h_f_m:
        raise NoWayPast(f"obstacle height {z_max_m:.3f} m is not below the swing height h_f = {h_f_m:.3f} m: "
                        "too tall to step over")
    phi = math.acos(1.0 - 2.0 * z_max_m / h_f_m) / (2.0 * math.pi)
    if phi <= lift_frac:
        return 0.0
    return abs(foot_move_m) / 2.0 * (1.0 - math.cos(math.pi * (phi - lift_frac) / (1.0 - 2.0 * lift_frac)))


def off_limits(cuboid: Cuboid, foot: FootEdges, safety_m: tuple[float, float],
               orbital_m: tuple[float, float] = (0.0, 0.0)) -> OffLimits:
    """(2.58-2.61)."""
    mox, moy = orbital_m
    msx, msy = safety_m
    return OffLimits(x_min_m=cuboid.x_min_m - mox - msx - foot.right_m,
                     x_max_m=cuboid.x_max_m + mox + msx + foot.left_m,
                     y_min_m=cuboid.y_min_m - moy - msy - foot.toe_m,
                     y_max_m=cuboid.y_max_m + moy + msy + foot.heel_m,
                     orbital_m=(mox, moy), safety_m=(msx, msy))


def off_limits_for_crossing(cuboid: Cuboid, foot: FootEdges, safety_m: tuple[float, float], h_f_m: float,
                            iters: int = 30, lift_frac: float = 0.0) -> OffLimits:
    """B with the orbital margin of the crossing move itself (B_y^max - B_y^min, feet together on
    the stamp): the fixed point of (2.60-2.62) along y.  Raises NoWayPast if too tall."""
    B = off_limits(cuboid, foot, safety_m)
    for _ in range(iters):
        move = B.y_max_m - B.y_min_m
        mo = orbital_margin_m(move, cuboid.z_max_m, h_f_m, lift_frac)
        B2 = off_limits(cuboid, foot, safety_m, (0.0, mo))
        if abs(B2.y_max_m - B.y_max_m) < 1e-12:
            return B2
        B = B2
    return B


def stamp_area_m(B: OffLimits, w_max_m: float) -> tuple[float, float]:
    """(2.63): the interval of stamping points; raises NoWayPast when it is empty."""
    require_positive("w_max_m", w_max_m, "m")
    lo, hi = B.y_max_m - w_max_m, B.y_min_m
    if lo > hi:
        raise NoWayPast(f"off-limits area {B.y_max_m - B.y_min_m:.3f} m deep is longer than the largest "
                        f"stride w_max = {w_max_m:.3f} m: no stamp area (2.63)")
    return lo, hi


def stamp_strides(l_stamp_y_m: float, l_n_y_m: float, w_max_m: float) -> tuple[float, int]:
    """(2.64): equal stride and (even) number of steps from l_n to the stamping point."""
    require_positive("w_max_m", w_max_m, "m")
    dist = l_stamp_y_m - l_n_y_m
    if dist < 0.0:
        raise InvalidParameter(f"stamping point {l_stamp_y_m:.3f} m is behind the current stepping point "
                               f"{l_n_y_m:.3f} m")
    if dist == 0.0:
        return 0.0, 0
    x = dist / (2.0 * w_max_m)
    floor_strict = math.ceil(x) - 1  # [x]: the largest integer strictly smaller than x
    n = 2 * (floor_strict + 1)
    return dist / n, n


def stepover_stride_m(B: OffLimits, l_stamp_y_m: float) -> float:
    """(2.65)."""
    return (B.y_max_m - l_stamp_y_m) / 2.0


@dataclass
class FootholdPlan:
    """Footholds planned past an obstacle: (side, x, y) with side +1 right, -1 left."""

    mode: str  # "clear", "step_over", "step_aside"
    footholds: list[tuple[int, float, float]]
    off_limits: OffLimits | None
    l_stamp_y_m: float | None = None
    w_stamp_m: float | None = None
    w_stepover_m: float | None = None
    messages: list[str] = field(default_factory=list)

    def inside_off_limits(self) -> list[int]:
        """Indices of footholds strictly inside B (must be empty for a valid plan)."""
        if self.off_limits is None:
            return []
        return [i for i, (_, x, y) in enumerate(self.footholds) if self.off_limits.contains(x, y)]


def plan_footholds(support: tuple[int, float, float], other: tuple[int, float, float], cuboid: Cuboid,
                   stride_m: float, w_max_m: float, h_f_m: float, half_width_m: float,
                   foot: FootEdges | None = None, safety_m: tuple[float, float] = (0.02, 0.02),
                   n_after: int = 4, max_side_shift_m: float = 0.6, width_max_m: float = 0.40,
                   w_approach_m: float | None = None, lift_frac: float = 0.0) -> FootholdPlan:
    """Footholds from the current ones (``support`` on the ground, ``other`` the foot that steps next)
    past ``cuboid``: straight on if no foothold falls in B, else step over with the stamp area,
    else (too tall, or B deeper than w_max) step aside by shifting the walking line.

    ``w_approach_m`` caps the strides of (2.64) (the thesis uses w_max there, giving the least
    steps but long ones; a smaller cap gives more, shorter steps to the stamp).  ``lift_frac``: the swing's
    lift then move, for the orbital margin (:func:`orbital_margin_m`).

    Raises NoWayPast when even stepping aside is impossible within ``max_side_shift_m`` or
    before the obstacle is reached."""
    foot = foot or FootEdges.table_2_1()
    require_positive("stride_m", stride_m, "m")
    if stride_m > w_max_m:
        raise InvalidParameter(f"nominal stride {stride_m} m exceeds w_max {w_max_m} m")
    side_s, x_s, y_s = support
    x_c = x_s - side_s * half_width_m  # centre line
    # ---- straight on?
    B0 = off_limits(cuboid, foot, safety_m, (0.0, orbital_margin_m(2.0 * stride_m, cuboid.z_max_m, h_f_m, lift_frac)
                                            if cuboid.z_max_m < h_f_m else 0.0))
    nominal: list[tuple[int, float, float]] = []
    y, side = y_s, side_s
    while y < B0.y_max_m + n_after * stride_m:
        y += stride_m
        side = -side
        nominal.append((side, x_c + side * half_width_m, y))
    lane_hit = any(B0.contains(x, yy) for _, x, yy in nominal)
    if not lane_hit:
        return FootholdPlan("clear", nominal, B0, messages=["no foothold in the off-limits area"])
    msgs: list[str] = []
    # ---- step over
    try:
        B = off_limits_for_crossing(cuboid, foot, safety_m, h_f_m, lift_frac=lift_frac)
        lo, hi = stamp_area_m(B, w_max_m)
        l_stamp = hi
        if l_stamp < y_s:
            raise NoWayPast(f"the stamp area ends at {hi:.3f} m, behind the support foot at {y_s:.3f} m")
        w_st, n = stamp_strides(l_stamp, y_s, w_max_m if w_approach_m is None else min(w_approach_m, w_max_m))
        w_so = stepover_stride_m(B, l_stamp)
        fh: list[tuple[int, float, float]] = []
        side, yy = side_s, y_s
        for k in range(n):
            side = -side
            yy = y_s + (k + 1) * w_st
            fh.append((side, x_c + side * half_width_m, yy))
        side = -side  # the trailing foot comes alongside: feet together on the stamp
        fh.append((side, x_c + side * half_width_m, l_stamp))
        y_land = l_stamp + 2.0 * w_so  # = B_y^max: each foot crosses in turn
        for _ in range(2):
            side = -side
            fh.append((side, x_c + side * half_width_m, y_land))
        yy = y_land
        for _ in range(n_after):
            side = -side
            yy += stride_m
            fh.append((side, x_c + side * half_width_m, yy))
        msgs.append(f"step over: stamp at {l_stamp:.3f} m after {n} strides of {w_st:.3f} m, each foot crosses "
                    f"{2 * w_so:.3f} m to {y_land:.3f} m")
        return FootholdPlan("step_over", fh, B, l_stamp, w_st, w_so, msgs)
    except NoWayPast as exc:
        msgs.append(f"cannot step over: {exc}")
    # ---- step aside: move the centre line so that both lanes clear B_x (no orbital margin sideways)
    Bs = off_limits(cuboid, foot, safety_m)
    left_c = Bs.x_min_m - half_width_m  # both feet at x <= B_x^min
    right_c = Bs.x_max_m + half_width_m
    target = left_c if abs(left_c - x_c) <= abs(right_c - x_c) else right_c
    shift = target - x_c
    if abs(shift) > max_side_shift_m:
        raise NoWayPast(f"stepping aside needs a {abs(shift):.3f} m sideways shift, more than the allowed "
                        f"{max_side_shift_m:.3f} m; and {msgs[-1]}")
    per_step = max(width_max_m / 2.0 - half_width_m, 0.0)  # line shift per two steps
    n_shift = int(math.ceil(abs(shift) / per_step)) * 2 if per_step > 0.0 else 10 ** 9
    if y_s + n_shift * stride_m > Bs.y_min_m:
        raise NoWayPast(f"stepping aside needs {n_shift} steps of {stride_m:.3f} m before the obstacle at "
                        f"{Bs.y_min_m:.3f} m, only {max(0.0, Bs.y_min_m - y_s):.3f} m left; and {msgs[-1]}")
    fh = []
    side, yy = side_s, y_s
    k = 0
    while yy < Bs.y_max_m + n_after * stride_m:
        k += 1
        side = -side
        yy += stride_m
        frac = min(1.0, k / max(n_shift, 1))
        fh.append((side, x_c + frac * shift + side * half_width_m, yy))
    msgs.append(f"step aside: walking line shifted {shift:+.3f} m over {n_shift} steps")
    return FootholdPlan("step_aside", fh, Bs, messages=msgs)


def swing_clears(cuboid: Cuboid, foot: FootEdges, l_from: tuple[float, float], l_to: tuple[float, float],
                 h_f_m: float, n: int = 2001) -> tuple[bool, float]:
    """Sample the swing sole of (2.31, 2.32) from l_from to l_to; returns (no contact with the
    cuboid, smallest vertical clearance [m] over the cuboid's footprint)."""
    t = np.linspace(0.0, 1.0, n)
    fx = l_from[0] + (l_to[0] - l_from[0]) / 2.0 * (1.0 - np.cos(np.pi * t))
    fy = l_from[1] + (l_to[1] - l_from[1]) / 2.0 * (1.0 - np.cos(np.pi * t))
    fz = h_f_m / 2.0 * (1.0 - np.cos(2.0 * np.pi * t))
    over = ((fx + foot.left_m > cuboid.x_min_m) & (fx - foot.right_m < cuboid.x_max_m)
            & (fy + foot.toe_m > cuboid.y_min_m) & (fy - foot.heel_m < cuboid.y_max_m))
    if not np.any(over):
        return True, float("inf")
    clearance = float(np.min(fz[over] - cuboid.z_max_m))
    return clearance > 0.0, clearance
