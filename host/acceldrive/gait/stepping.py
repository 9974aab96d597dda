"""Stepping-point control (thesis 2.4): convergence gain, swing-leg trajectories,
replanning on ZMP, the virtual energy and the limit of manipulable speed.

    (2.30)  x'_n = k_tr (x_ncmd - x_n) + x'_ncmd          desired velocity at the changeover
    (2.31)  l(t)   = w_s/2 (1 - cos(pi t / T)) + l_p,  w_s = l_ch - l_p   swing tip, horizontal
    (2.32)  l_h(t) = h_f/2 (1 - cos(2 pi t / T))                          swing tip height
    (2.56), (2.57)  the same over one VSP walking cycle (t from mid single support), see
            :func:`swing_tip_cycle`
    (2.33-2.40) r_max, r'_max from the torque limit through the COG and swing-tip Jacobians
    (2.41)  T_m = -sqrt(h/g) ln((-r_max + r'_max/w)/(r_max + r'_max/w))
    (2.43-2.46) r0 = k r0'/r'_max r_max, velocity ratio per step and the range of k
    (2.47-2.50) K = M r'^2/2, U = -M g r^2/(2h), E_max = M r'_max^2/2 - M g r_max^2/(2h),
            speed manipulable iff K + U < E_max
    (2.51), (2.52)  limit of the collision impulse |F_dis/M + r'| < sqrt(2 E_max/M + (g/h)|r|^2)

Replanning (2.4.1): the ZMP is watched every cycle; when it leaves its stable area the
trajectory is replanned from the measured COG state with (2.3, 2.4) (passive to the
disturbance) and the next stepping point with (2.15) targeting (2.30).  The stepping point
is limited to the leg's reach r_max from the COG at the changeover: a point beyond it is
*degraded* (clamped, reported in :class:`StepDecision`), and the energy test (2.50) tells
beforehand whether the clamped steps can still bring the speed back (no fall) or not
(``fall_predicted``).

Readings:
* (2.33, 2.34) take tau_max as the box |tau_i| <= tau_max,i; the largest COG (swing-tip)
  acceleration along an axis is then the L1 norm of that row of J H^-1 times tau_max.
* (2.35) is signed (COG decelerating at the step); magnitudes are used.  Note that
  (2.35, 2.37) give r'_gmax = w coth(wT/2) r_gmax, exactly the orbit of (2.41) with T_m = T.
* (2.39, 2.40) min is per axis.
* (2.50)-(2.52) are evaluated per axis (the thesis's vectors with the norm of each axis);
  :func:`impulse_limit_Ns` gives the largest impulse along the velocity direction.
* "Fall" in the simulated check (tests/gait/test_energy.py) means the COG gets farther
  than r_max from its support before the step can be taken.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acceldrive.gait.errors import InvalidParameter, SpeedBeyondLimit, require_finite, require_positive
from acceldrive.gait.lipm import (ArrayLike, changeover, future_abs, omega_rad_s, orbital_energy_J,
                                  stepping_point_convergent)
from acceldrive.gait.params import G_M_S2


def convergent_velocity_m_s(x_cmd_m: ArrayLike, v_cmd_m_s: ArrayLike, x_n_m: ArrayLike, k_tr_1_s: float) -> np.ndarray:
    """Desired COG velocity at the changeover, converging to the desired trajectory (eq. 2.30)."""
    require_finite("k_tr_1_s", k_tr_1_s)
    if k_tr_1_s < 0.0:
        raise InvalidParameter(f"convergence gain k_tr must be >= 0 1/s, got {k_tr_1_s}")
    return k_tr_1_s * (np.asarray(x_cmd_m, dtype=float) - np.asarray(x_n_m, dtype=float)) + np.asarray(v_cmd_m_s, dtype=float)


# --------------------------------------------------------------------------- swing leg

@dataclass(frozen=True)
class SwingSample:
    """Swing tip horizontal position/velocity/acceleration (m, m/s, m/s^2) and height (same units)."""

    pos_m: np.ndarray
    vel_m_s: np.ndarray
    acc_m_s2: np.ndarray
    h_m: float
    hd_m_s: float
    hdd_m_s2: float


def swing_tip(t_s: float, l_p_m: ArrayLike, l_ch_m: ArrayLike, T_s: float, h_f_m: float,
              lift_s: float = 0.0) -> SwingSample:
    """Swing tip over one step of period T (eq. 2.31, 2.32): lifts off l_p and lands on l_ch
    with zero velocity; the height peaks at h_f at T/2.  t is clipped to [0, T].

    ``lift_s`` (0 in the thesis): lift then move -- the horizontal cosine of (2.31) runs over
    [lift, T - lift] instead of [0, T], the height of (2.32) unchanged, so the sole rises and comes
    down vertically for ``lift_s`` at each end (its orbital margin: obstacle.orbital_margin_m)."""
    require_positive("walking cycle T_s", T_s, "s")
    if not 0.0 <= lift_s < T_s / 2.0:
        raise InvalidParameter(f"swing lift time {lift_s} s must be in [0, T/2 = {T_s / 2.0}) s")
    t = float(np.clip(t_s, 0.0, T_s))
    lp, lc = np.asarray(l_p_m, dtype=float), np.asarray(l_ch_m, dtype=float)
    ws = lc - lp
    tm = t - lift_s  # time into the horizontal move
    a = np.pi / (T_s - 2.0 * lift_s)
    if lift_s > 0.0 and not 0.0 < tm < T_s - 2.0 * lift_s:  # vertical only: at rest on l_p or l_ch
        pos, vel, acc = (lp.copy() if tm <= 0.0 else lc.copy()), np.zeros_like(ws), np.zeros_like(ws)
    else:
        pos = ws / 2.0 * (1.0 - np.cos(a * tm)) + lp
        vel = ws / 2.0 * a * np.sin(a * tm)
        acc = ws / 2.0 * a * a * np.cos(a * tm)
    b = 2.0 * np.pi / T_s
    return SwingSample(pos, vel, acc, h_f_m / 2.0 * (1.0 - np.cos(b * t)), h_f_m / 2.0 * b * np.sin(b * t),
                       h_f_m / 2.0 * b * b * np.cos(b * t))


def swing_tip_cycle(t_s: float, l_im2: ArrayLike, l_i: ArrayLike, l_im1: ArrayLike, l_ip1: ArrayLike,
                    t_single_s: float, t_double_s: float, h_f_m: float, overlap_s: float = 0.0,
                    lift_s: float = 0.0) -> SwingSample:
    """Swing tip over one VSP walking cycle, t from the middle of the current single support
    (eq. 2.56, 2.57): first the leg landing on l(i) (coming from l(i-2)) finishes its swing,
    it stays on l(i) through double support, then the other leg swings from l(i-1) to l(i+1).

    ``overlap_s`` (0 in the thesis): each swing starts that long before the single support and
    lands that long after it, i.e. lasts T_single + 2 overlap, so that the sole is off the ground
    for the whole planned single support although a real leg unloads and lands with a lag.
    ``lift_s``: :func:`swing_tip`'s lift then move."""
    require_positive("t_single_s", t_single_s, "s")
    require_positive("t_double_s", t_double_s, "s")
    ts, td, ov = t_single_s, t_double_s, overlap_s
    if not 0.0 <= ov < td / 2.0:
        raise InvalidParameter(f"swing overlap {ov} s must be in [0, T_double/2 = {td / 2.0}) s")
    zero = np.zeros_like(np.asarray(l_i, dtype=float))
    if t_s < ts / 2.0 + ov:
        s = swing_tip(t_s + ts / 2.0 + ov, l_im2, l_i, ts + 2.0 * ov, h_f_m, lift_s)
    elif t_s <= ts / 2.0 + td - ov:
        return SwingSample(np.asarray(l_i, dtype=float).copy(), zero, zero.copy(), 0.0, 0.0, 0.0)
    else:
        s = swing_tip(t_s - td - ts / 2.0 + ov, l_im1, l_ip1, ts + 2.0 * ov, h_f_m, lift_s)
    return s


# --------------------------------------------------------------------------- limits and energy

@dataclass(frozen=True)
class ManipulableLimits:
    """Limit of manipulable speed (2.33-2.41, 2.49), per axis (x lateral, y travel)."""

    r_max_m: np.ndarray
    v_max_m_s: np.ndarray
    t_m_s: np.ndarray  # (2.41) walking cycle at maximum speed, per axis
    e_max_J: np.ndarray  # (2.49)
    mass_kg: float
    h_m: float
    detail: dict = field(default_factory=dict)

    @classmethod
    def from_reach(cls, r_max_m: ArrayLike, T_s: float, mass_kg: float, h_m: float,
                   g_m_s2: float = G_M_S2) -> "ManipulableLimits":
        """Limits when the reach r_max at step period T binds: r'_max = w r_max coth(wT/2),
        the orbit of (2.41) with T_m = T (and of 2.35/2.37)."""
        require_positive("T_s", T_s, "s")
        w = omega_rad_s(h_m, g_m_s2)
        r = np.abs(np.asarray(r_max_m, dtype=float))
        v = w * r / np.tanh(w * T_s / 2.0)
        return cls._build(r, v, mass_kg, h_m, g_m_s2, {})

    @classmethod
    def from_torque(cls, j_cog: np.ndarray, j_tip: np.ndarray, inertia: np.ndarray, tau_max_Nm: ArrayLike,
                    T_s: float, mass_kg: float, h_m: float, g_m_s2: float = G_M_S2) -> "ManipulableLimits":
        """(2.33-2.40) from the COG and swing-tip Jacobians (rows x, y), the joint-space inertia H
        and the joint torque limits.  See the module note for the reading of tau_max."""
        require_positive("T_s", T_s, "s")
        w = omega_rad_s(h_m, g_m_s2)
        hinv = np.linalg.inv(inertia)
        tau = np.abs(np.broadcast_to(np.asarray(tau_max_Nm, dtype=float), (inertia.shape[0],)))
        acc_g = np.abs(np.asarray(j_cog)[:2] @ hinv) @ tau  # (2.33)
        acc_t = np.abs(np.asarray(j_tip)[:2] @ hinv) @ tau  # (2.34)
        wt = w * T_s
        v_g = np.abs(np.sinh(wt) / w / (1.0 - np.cosh(wt))) * acc_g  # (2.35): coth(wT/2)/w
        v_t = T_s / np.pi * acc_t  # (2.36)
        r_g = acc_g / (w * w)  # (2.37)
        r_t = T_s ** 2 / np.pi ** 2 * acc_t  # (2.38)
        detail = {"acc_cog_max_m_s2": acc_g, "acc_tip_max_m_s2": acc_t, "r_g_m": r_g, "r_t_m": r_t,
                  "v_g_m_s": v_g, "v_t_m_s": v_t}
        return cls._build(np.minimum(r_g, r_t), np.minimum(v_g, v_t), mass_kg, h_m, g_m_s2, detail)  # (2.39, 2.40)

    @classmethod
    def _build(cls, r: np.ndarray, v: np.ndarray, mass_kg: float, h_m: float, g_m_s2: float,
               detail: dict) -> "ManipulableLimits":
        require_positive("mass_kg", mass_kg, "kg")
        w = omega_rad_s(h_m, g_m_s2)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = (-r + v / w) / (r + v / w)
            t_m = np.where(ratio > 0.0, -np.log(ratio) / w, np.inf)  # (2.41)
        e_max = 0.5 * mass_kg * v * v - 0.5 * mass_kg * w * w * r * r  # (2.49)
        return cls(r_max_m=r, v_max_m_s=v, t_m_s=t_m, e_max_J=e_max, mass_kg=mass_kg, h_m=h_m, detail=detail)

    def energy_J(self, r_m: ArrayLike, v_m_s: ArrayLike) -> np.ndarray:
        """K + U per axis (2.47, 2.48)."""
        return orbital_energy_J(r_m, v_m_s, self.mass_kg, self.h_m)

    def manipulable(self, r_m: ArrayLike, v_m_s: ArrayLike) -> np.ndarray:
        """(2.50) per axis: True where the speed can still be manipulated by stepping."""
        return self.energy_J(r_m, v_m_s) < self.e_max_J

    def speed_limit_m_s(self, r_m: ArrayLike) -> np.ndarray:
        """(2.51): the largest |r'| that is still manipulable at COG offset r."""
        w2 = G_M_S2 / self.h_m
        r = np.asarray(r_m, dtype=float)
        return np.sqrt(np.clip(2.0 * self.e_max_J / self.mass_kg + w2 * r * r, 0.0, None))

    def impulse_limit_Ns(self, r_m: ArrayLike, v_m_s: ArrayLike) -> np.ndarray:
        """(2.52): largest collision impulse [N s] along the current velocity direction per axis
        (the impulse against the velocity may be larger: this is the worst direction)."""
        return self.mass_kg * np.clip(self.speed_limit_m_s(r_m) - np.abs(np.asarray(v_m_s, dtype=float)), 0.0, None)


def velocity_ratio_per_step(k: float, r_max_m: float, v_max_m_s: float, h_m: float, g_m_s2: float = G_M_S2) -> float:
    """(2.44, 2.45): r'_ch(i+1) / r'_ch(i) when the stepping point is r0 = k r0'/r'_max r_max (2.43)."""
    w2 = g_m_s2 / h_m
    return float(((1.0 - 2.0 * k) * w2 * r_max_m ** 2 + v_max_m_s ** 2) / (-w2 * r_max_m ** 2 + v_max_m_s ** 2))


def k_range(r_max_m: float, v_max_m_s: float, h_m: float, g_m_s2: float = G_M_S2) -> tuple[float, float]:
    """(2.46): the open interval of k for which the velocity converges to zero step by step."""
    return (1.0, float(v_max_m_s ** 2 / (g_m_s2 / h_m * r_max_m ** 2)))


def check_speed_request(v_cmd_m_s: ArrayLike, limits: ManipulableLimits, margin: float = 0.9) -> np.ndarray:
    """Refuse a commanded steady speed beyond ``margin`` x r'_max (per axis): SpeedBeyondLimit
    names the axis, the request and the limit.  Returns the request as an array when accepted."""
    v = np.abs(np.asarray(v_cmd_m_s, dtype=float))
    lim = margin * limits.v_max_m_s
    bad = np.nonzero(v > lim)[0] if v.ndim else (np.array([0]) if v > lim else np.array([], dtype=int))
    if bad.size:
        i = int(bad[0])
        vi = float(v.flat[i])
        li = float(np.asarray(lim).flat[i] if np.ndim(lim) else lim)
        raise SpeedBeyondLimit(f"commanded speed {vi:.3f} m/s on axis {'xy'[i] if v.ndim else 'x'} is beyond "
                               f"the manipulable limit {li:.3f} m/s ({margin:.0%} of r'_max, eq. 2.40/2.46)")
    return np.asarray(v_cmd_m_s, dtype=float)


# --------------------------------------------------------------------------- replanning

def zmp_in_area(zmp_m: ArrayLike, lo_m: ArrayLike, hi_m: ArrayLike) -> bool:
    """True while the ZMP is inside its stable area [lo, hi] (per axis); the trigger of 2.4.1."""
    z = np.asarray(zmp_m, dtype=float)
    return bool(np.all(z >= np.asarray(lo_m)) and np.all(z <= np.asarray(hi_m)))


@dataclass(frozen=True)
class StepDecision:
    """Outcome of one stepping-point decision (2.15 + 2.30), with the energy check (2.50)."""

    l_ch_m: np.ndarray  # stepping point actually commanded (after any clamp)
    l_ideal_m: np.ndarray  # the (2.15) solution before the reach limit
    v_target_m_s: np.ndarray  # (2.30)
    x_ch_m: np.ndarray  # predicted COG at the changeover (2.7)
    v_ch_m_s: np.ndarray  # predicted COG velocity at the changeover (2.6)
    energy_J: np.ndarray  # K + U after the step about the commanded point (2.47, 2.48)
    e_max_J: np.ndarray
    degraded: bool  # stepping point clamped to the reach
    fall_predicted: bool  # energy not below E_max on some axis: speed no longer manipulable
    message: str


class StepPlanner:
    """Stepping-point control with supporting-point changeovers (thesis 2.2.2 and 2.4).

    Each call of :meth:`decide` takes the *measured* COG state relative to the current
    support, predicts the changeover with (2.5, 2.6) -- this is the replanning of 2.4.1,
    passive to whatever disturbance changed the state -- and picks the next stepping point
    by (2.15) so that the velocity one step later meets (2.30).  The point is limited to
    |x_ch - l_ch| <= r_max per axis; a clamped point is reported as degraded, and the
    virtual energy about it is compared with E_max (2.50) to predict a fall.  The reach is
    applied twice: |x_ch - l_ch| <= r_max at this changeover and |x_n - l_ch| <= r_max at the
    next one (x_n from 2.12), so the chosen point never lets the COG run out of reach before
    the following step; when no point satisfies both, the fall is predicted one step ahead.
    """

    def __init__(self, h_m: float, T_s: float, limits: ManipulableLimits, k_tr_1_s: float,
                 g_m_s2: float = G_M_S2) -> None:
        require_positive("T_s", T_s, "s")
        self.h_m, self.T_s, self.limits, self.k_tr_1_s, self.g = h_m, T_s, limits, k_tr_1_s, g_m_s2
        omega_rad_s(h_m, g_m_s2)

    def decide(self, r_m: ArrayLike, v_m_s: ArrayLike, l0_m: ArrayLike, t_to_change_s: float,
               x_cmd_next_m: ArrayLike, v_cmd_next_m_s: ArrayLike, T_next_s: float | None = None,
               l_lo_m: ArrayLike | None = None, l_hi_m: ArrayLike | None = None,
               next_min_width_m: float | None = None, next_side: float = 0.0) -> StepDecision:
        """Next stepping point from the measured COG (r relative to the support l0, velocity),
        ``t_to_change_s`` before the changeover.  ``x_cmd_next_m``/``v_cmd_next_m_s``: the desired
        COG at the changeover after the next one (one period T later), the targets of (2.30).
        ``T_next_s`` overrides the period of the next step (e.g. T_m while recovering);
        ``l_lo_m``/``l_hi_m`` are absolute bounds on the stepping point (e.g. no leg crossing).
        ``next_min_width_m``/``next_side`` (one axis only): look one step further and keep only
        points after which the *following* step, landing on side ``next_side`` (+1/-1) at least
        ``next_min_width_m`` from this one, can still keep the COG within reach (viability)."""
        T = self.T_s if T_next_s is None else T_next_s
        require_positive("T_next_s", T, "s")
        ch = changeover(r_m, v_m_s, max(t_to_change_s, 0.0), l0_m, l0_m, self.h_m, self.g)
        l_ideal = stepping_point_convergent(ch.x_ch_m, ch.v_m_s, x_cmd_next_m, v_cmd_next_m_s, self.k_tr_1_s,
                                            T, self.h_m, self.g)
        # Reach: |x_ch - l_ch| <= r_max now and |x_n - l_ch| <= r_max at the next changeover
        # (|r| has no interior maximum along 2.3 since r'' = w^2 r, so the two ends suffice).
        w = omega_rad_s(self.h_m, self.g)
        c, s = np.cosh(w * T), np.sinh(w * T)
        rmax = self.limits.r_max_m
        x, v = ch.x_ch_m, ch.v_m_s
        y_lo = np.maximum(-rmax, (-rmax - v * s / w) / c)
        y_hi = np.minimum(rmax, (rmax - v * s / w) / c)
        if l_hi_m is not None:  # l <= l_hi  <=>  y >= x - l_hi
            y_lo = np.maximum(y_lo, x - np.asarray(l_hi_m, dtype=float))
        if l_lo_m is not None:
            y_hi = np.minimum(y_hi, x - np.asarray(l_lo_m, dtype=float))
        reachable = bool(np.all(y_lo <= y_hi))
        y_ideal = x - l_ideal
        # if no point keeps the COG within reach, brake as hard as the reach allows
        y_cmd = np.where(y_lo <= y_hi, np.clip(y_ideal, y_lo, y_hi), np.where(v > 0.0, y_lo, y_hi))
        if next_min_width_m is not None and reachable and np.ndim(x) == 0:
            ys = np.linspace(float(y_lo), float(y_hi), 201)
            ls = float(x) - ys
            xn = ls + ys * c + float(v) * s / w
            vn = ys * w * s + float(v) * c
            lo2 = np.maximum(-rmax, (-rmax - vn * s / w) / c)
            hi2 = np.minimum(rmax, (rmax - vn * s / w) / c)
            if next_side > 0:  # l2 >= l + width  <=>  y2 <= x_n - l - width
                hi2 = np.minimum(hi2, xn - ls - next_min_width_m)
            elif next_side < 0:
                lo2 = np.maximum(lo2, xn - ls + next_min_width_m)
            viable = lo2 <= hi2
            if viable.any():
                cand = ys[viable]
                y_cmd = cand[np.argmin(np.abs(cand - float(y_ideal)))]
            else:
                reachable = False
        l_cmd = x - y_cmd
        degraded = bool(np.any(np.abs(l_cmd - l_ideal) > 1e-12))
        x_n, _ = future_abs(ch.x_ch_m, ch.v_m_s, l_cmd, T, self.h_m, self.g)
        v_t = np.asarray(v_cmd_next_m_s, dtype=float) + self.k_tr_1_s * (np.asarray(x_cmd_next_m, dtype=float) - x_n)
        e = self.limits.energy_J(ch.x_ch_m - l_cmd, ch.v_m_s)
        fall = bool(np.any(e >= self.limits.e_max_J)) or not reachable
        msgs = []
        if not reachable:
            msgs.append("no stepping point keeps the COG within the reach r_max at the next changeover: fall predicted")
        if degraded:
            msgs.append("stepping point limited by the reach r_max = "
                        + ", ".join(f"{v:.3f}" for v in np.atleast_1d(rmax)) + " m (ideal "
                        + ", ".join(f"{v:.3f}" for v in np.atleast_1d(l_ideal)) + " m)")
        if fall:
            msgs.append("virtual energy " + ", ".join(f"{v:.2f}" for v in np.atleast_1d(e)) + " J is not below E_max "
                        + ", ".join(f"{v:.2f}" for v in np.atleast_1d(self.limits.e_max_J))
                        + " J (2.50): speed no longer manipulable, fall predicted")
        return StepDecision(l_ch_m=l_cmd, l_ideal_m=l_ideal, v_target_m_s=v_t, x_ch_m=ch.x_ch_m, v_ch_m_s=ch.v_m_s,
                            energy_J=e, e_max_J=self.limits.e_max_J, degraded=degraded, fall_predicted=fall,
                            message="; ".join(msgs) or "ok")
