"""Shove recovery on the lateral LIPM (thesis 2.4.4, 2.4.5, Fig. 2-15): a reference simulation
of the pendulum model itself, against which the virtual-energy prediction (2.47-2.52) is checked.

Model (one horizontal axis, the lateral x):
* r'' = w^2 (r - z) about the support foot (2.2); z is the ZMP offset, 0 for the thesis's
  passive method, within the sole (|z| <= half the sole width) for the ankle-torque baseline.
* Feet alternate at +-b on the nominal gait; the nominal step period T gives the steady
  sway of (2.16): at each changeover the COG is on the midline moving toward the new
  support foot at w b tanh(wT/2).
* Stepping-point modification (:class:`~acceldrive.gait.stepping.StepPlanner`): the next
  stepping point from (2.15) + (2.30), limited by the reach r_max and by no leg crossing
  (the swing foot stays at least ``min_width_m`` on its own side of the support foot).
  After a disturbance (the ZMP of the nominal plan leaves the sole: 2.4.1) the robot
  steps at the fastest swing period T_m until it is back on the desired trajectory, and it
  steps early (but never before T_m) when the COG reaches the reach limit.
* Fall: the COG farther than r_max from its support foot.
* Without stepping-point modification the feet stay on the nominal points and the ankle
  counters the disturbance with the ZMP (z = clip(K xi_err), xi = r + r'/w, K = 1.5 so
  that xi_err' = w (1 - K) xi_err decays at w/2 while z is not clipped), the "counteract
  and reject" approach that the thesis contrasts with (2.4.1).
* The disturbance is detected at once (the thesis's ZMP trigger fires within a sample of
  a velocity jump); recovery ends when a changeover is within 5 mm and 10 mm/s of the
  desired sway.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acceldrive.gait.errors import InvalidParameter, require_positive
from acceldrive.gait.lipm import omega_rad_s, orbital_energy_J
from acceldrive.gait.stepping import ManipulableLimits, StepPlanner


@dataclass(frozen=True)
class LateralGait:
    """Parameters of the lateral reference simulation (SI units)."""

    mass_kg: float = 38.4  # Table 2.2
    h_m: float = 0.80  # pendulum height (COG height + VSP depth)
    T_s: float = 1.0  # nominal step period
    T_m_s: float = 0.6  # ASSUMED fastest swing period (2.41 at the limit); the thesis gives none
    half_width_m: float = 0.09  # feet at +-b (hip width 0.18 m, params.Biped3DParams)
    r_max_m: float = 0.25  # ASSUMED lateral leg reach from the COG (`acceldrive gait limits`: 0.16 m from 20.1 N m)
    min_width_m: float = 0.10  # no leg crossing: swing foot >= this far on its own side
    half_sole_m: float = 0.07  # ankle baseline: |z| <= half the sole width (0.14 m)
    k_tr_1_s: float = 4.0  # (2.30) gain: back on the desired sway within 3 steps after 2 N s
    lookahead: bool = False  # keep only stepping points after which the next step is still viable
    dt_s: float = 1e-3

    def limits(self) -> ManipulableLimits:
        """Limit of manipulable speed with the reach binding at T_m (2.35-2.41, 2.49)."""
        return ManipulableLimits.from_reach(self.r_max_m, self.T_m_s, self.mass_kg, self.h_m)

    @property
    def v_steady_m_s(self) -> float:
        """Lateral COG speed at the changeover of the nominal sway [m/s]."""
        w = omega_rad_s(self.h_m)
        return float(w * self.half_width_m * np.tanh(w * self.T_s / 2.0))


@dataclass
class ShoveResult:
    """Outcome of one shove run."""

    survived: bool
    impulse_Ns: float
    energy_after_J: float  # virtual energy about the support right after the impulse (2.47, 2.48)
    e_max_J: float
    predicted_survive: bool  # (2.50) evaluated right after the impulse
    steps_to_recover: int | None  # changeovers after the impulse until back on the desired trajectory
    fall_time_s: float | None
    max_abs_r_m: float
    fall_predicted_at_s: float | None  # first planner decision that predicted the fall
    footholds_m: list[float] = field(default_factory=list)
    changeover_times_s: list[float] = field(default_factory=list)


def simulate_lateral_shove(gait: LateralGait, impulse_Ns: float, t_impulse_s: float = 9.5,
                           toward_swing_side: bool = True, modify_steps: bool = True,
                           t_end_s: float = 25.0, x_tol_m: float = 0.005, v_tol_m_s: float = 0.01) -> ShoveResult:
    """Run the lateral gait from t = 0 with an impulse at ``t_impulse_s`` (Fig. 2-15: 2 N s at 9.5 s).

    ``toward_swing_side``: the push points from the support foot toward the midline (the side
    the swing foot can catch); otherwise over the support foot."""
    require_positive("dt_s", gait.dt_s, "s")
    if impulse_Ns < 0.0:
        raise InvalidParameter(f"impulse_Ns is a magnitude, must be >= 0 N s, got {impulse_Ns}")
    if not gait.T_m_s <= gait.T_s:
        raise InvalidParameter(f"fastest swing T_m_s={gait.T_m_s} s must not exceed the nominal T_s={gait.T_s} s")
    w = omega_rad_s(gait.h_m)
    lim = gait.limits()
    planner = StepPlanner(gait.h_m, gait.T_s, lim, gait.k_tr_1_s)
    vs, b, dt = gait.v_steady_m_s, gait.half_width_m, gait.dt_s
    foot = -b  # changeover at t = 0 onto the foot at -b, COG on the midline moving toward it
    side = -1.0  # which foot supports: -1 the foot on the -x side, +1 the other (alternates)
    x, v = 0.0, -vs
    t, t_last = 0.0, 0.0
    T_cur = gait.T_s
    recovering = False
    pushed = False
    e_after = float("nan")
    steps_after, recovered_at = 0, None
    fall_pred_at = None
    max_r = 0.0
    feet, times = [foot], [0.0]
    # nominal relative trajectory of the current step (for the ankle baseline and the ZMP trigger)
    r_nom0, v_nom0 = x - foot, v
    n_end = int(round(t_end_s / dt))
    for _ in range(n_end):
        r = x - foot
        tau = t - t_last
        c, s = np.cosh(w * tau), np.sinh(w * tau)
        r_nom, v_nom = r_nom0 * c + v_nom0 * s / w, r_nom0 * w * s + v_nom0 * c
        z = 0.0
        if not modify_steps:
            xi_err = (r - r_nom) + (v - v_nom) / w
            z = float(np.clip(1.5 * xi_err, -gait.half_sole_m, gait.half_sole_m))
        # exact step of r'' = w^2 (r - z) with z held over dt
        q = r - z
        q, v = q * np.cosh(w * dt) + v / w * np.sinh(w * dt), q * w * np.sinh(w * dt) + v * np.cosh(w * dt)
        r = q + z
        x = r + foot
        t += dt
        if not pushed and t >= t_impulse_s - 1e-12:
            away = -side if toward_swing_side else side
            v += away * impulse_Ns / gait.mass_kg
            pushed = True
            e_after = float(orbital_energy_J(r, v, gait.mass_kg, gait.h_m))
            # a velocity jump puts the ZMP of the nominal plan out of the sole: replan (2.4.1)
            recovering = impulse_Ns > 0.0
        max_r = max(max_r, abs(r))
        if abs(r) > gait.r_max_m:
            return ShoveResult(False, impulse_Ns, e_after, float(lim.e_max_J), bool(e_after < lim.e_max_J),
                               None, t, max_r, fall_pred_at, feet, times)
        tau = t - t_last
        due = tau >= T_cur - 1e-12
        early = modify_steps and recovering and tau >= gait.T_m_s - 1e-12 and abs(r) >= 0.98 * gait.r_max_m
        if not (due or early):
            continue
        # ---- changeover
        v_cmd = vs * side  # at the following changeover, toward the foot after next (this side again)
        new_side = -side  # the swing foot lands on the other side
        if modify_steps:
            T_next = gait.T_m_s if recovering else gait.T_s
            lo = foot + gait.min_width_m if new_side > 0 else None
            hi = foot - gait.min_width_m if new_side < 0 else None
            d = planner.decide(r, v, foot, 0.0, 0.0, v_cmd, T_next_s=T_next, l_lo_m=lo, l_hi_m=hi,
                               next_min_width_m=gait.min_width_m if gait.lookahead else None, next_side=side)
            if d.fall_predicted and fall_pred_at is None:
                fall_pred_at = t
            new_foot = float(d.l_ch_m)
        else:
            T_next = gait.T_s
            new_foot = -foot
        foot, side, t_last, T_cur = new_foot, new_side, t, T_next
        feet.append(foot)
        times.append(t)
        r_nom0, v_nom0 = -b * side, vs * side  # nominal: on the midline, toward the new foot
        if pushed:
            steps_after += 1
            on_track = abs(x) < x_tol_m and abs(abs(v) - vs) < v_tol_m_s and np.sign(v) == side
            if on_track and recovered_at is None:
                recovered_at = steps_after
            if on_track:
                recovering = False
    return ShoveResult(True, impulse_Ns, e_after, float(lim.e_max_J), bool(e_after < lim.e_max_J), recovered_at,
                       None, max_r, fall_pred_at, feet, times)


def largest_survivable_impulse_Ns(gait: LateralGait, modify_steps: bool = True, toward_swing_side: bool = True,
                                  hi_Ns: float = 40.0, iters: int = 22, **kw) -> float:
    """Bisection on the impulse magnitude for the largest one the simulation survives [N s]."""
    lo, hi = 0.0, hi_Ns
    if not simulate_lateral_shove(gait, 0.0, modify_steps=modify_steps, **kw).survived:
        return 0.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if simulate_lateral_shove(gait, mid, modify_steps=modify_steps, toward_swing_side=toward_swing_side, **kw).survived:
            lo = mid
        else:
            hi = mid
    return lo


def predicted_impulse_limit_Ns(gait: LateralGait, t_impulse_s: float = 9.5) -> float:
    """(2.52) at the unperturbed state at ``t_impulse_s``: the impulse that brings K + U to E_max."""
    w = omega_rad_s(gait.h_m)
    vs, b = gait.v_steady_m_s, gait.half_width_m
    n = int(np.floor(t_impulse_s / gait.T_s + 1e-9))
    tau = t_impulse_s - n * gait.T_s
    foot = -b if n % 2 == 0 else b
    r0, v0 = -foot, vs * np.sign(foot)
    r = r0 * np.cosh(w * tau) + v0 / w * np.sinh(w * tau)
    v = r0 * w * np.sinh(w * tau) + v0 * np.cosh(w * tau)
    return float(gait.limits().impulse_limit_Ns(r, v))
