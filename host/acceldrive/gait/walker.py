"""3-D walking reference from the VSP planner (thesis 2.5.1: eq. 2.53-2.57, with 2.30 and 2.17).

Lateral (x) and travel (y) directions are planned individually, as in the thesis's 3-D
experiment (2.5.4).  Footholds F[k] alternate sides (even k on +x, the right foot); the
walking cycle c runs from the middle of the single support on F[c+1] to the middle of the
single support on F[c+2]; in the thesis's indices i-2, i-1, i, i+1 = c, c+1, c+2, c+3:

* COG: (2.53-2.55) per axis, r relative to the VSP at F[c+1], the VSP moving to F[c+2]
  during the double support; height constant at h_g (the LIPM plane).
* swing sole: (2.56, 2.57): the foot from F[c] lands on F[c+2] in the first half, rests
  through double support, then the foot on F[c+1] swings to F[c+3].
* stepping point: at the start of cycle c the state at the start of cycle c+1 is predicted
  (the displacement F[c+2] - F[c+1] is already fixed, its swing is under way) and F[c+3]
  is chosen so that the divergent component r + r'/w at the start of cycle c+2, relative
  to F[c+3], is the nominal one, biased by ``k_tr_1_s`` against the offset of the footholds
  from the desired ones (gradual convergence, the role of 2.30).  Reading: a velocity
  target as in (2.30) (:func:`~acceldrive.gait.vsp.vsp_delta_convergent`) leaves the
  divergent mode uncontrolled over a VSP cycle -- in a test a 0.1 mm/s error grew about
  1000-fold per 2 s cycle -- while the divergent component, which (2.30) with
  k_tr = w = sqrt(g/h) equals in the classic changeover planner, is what the one stepping
  point per cycle can and must place.  The stride is limited to
  [0, stride_max] along y and the step width to [width_min, width_max] along x; a limited
  foothold is reported (``degraded`` and a message on the cycle), never silently used.
* ZMP reference: u + d/(h_g + d)(COG - u) (2.17), u the VSP.

Replanning (2.4.1): :meth:`VspWalker.replan_at` takes a COG state measured at any time,
makes the running cycle pass through it (passive to the disturbance), redirects the landing
foot if it is still in the air (quintic blend, continuous to the acceleration) and replans
every foothold after it; :class:`~acceldrive.gait.closedloop.GaitLoop` calls it when the
measured ZMP leaves the stance sole.  The gait returns to its nominal *relative* state
by the divergent-component placement; the absolute walking line returns only with
``k_tr_1_s`` > 0 (see WalkParams), slowly, because each foothold moves the divergent mode.

Per-cycle gait (:meth:`VspWalker.from_footholds` ``cycle_params``, :meth:`VspWalker.continued`): each cycle c
may have its own double-support time T_double(c) and the swing landing in it (on F[c+2]) its own swing height
h_f and lift time; T_single, h_g, the VSP depth, the overlap, the stride and the limits stay one value for the
walk (a differing one is refused, naming the field).  How it is read: (2.53-2.55) hold per cycle with that
cycle's T_double (the cycle starts at mid single support, so a changed double support changes only the VSP's
motion inside it; position, velocity and acceleration stay continuous at the boundaries because each cycle
starts from the end state of the one before).  Cycle c starts at t_c = c T_cycle + sum_{j<c} (T_double(j) -
T_double) (cumulative; with one timing for all cycles the cycle is found as floor(t / T_cycle), exactly as
before the per-cycle timing existed).  A swing lifts off in the second half of cycle c and lands in the first
half of cycle c+1 (on F[c+3]); it lasts T_single + 2 overlap whatever the double supports, and it uses the
swing height and lift of the cycle it lands in for its whole flight.  The bounded solution of from_footholds
integrates xi backward with each cycle's T_cycle and VSP term; the nominal end state (apex, v_mid) is the last
cycle's gait, the nominal start the first cycle's.

Announcement (:meth:`VspWalker.continued`): the bounded COG plan of from_footholds depends on every foothold
ahead (xi is integrated from the end), so planning an obstacle's footholds from t = 0 would move the COG
before the obstacle is known (0.34 mm and 1.2 mm/s at the announcement for the Table 2.3 spanner).  Instead
the walk keeps its cycles up to the first one it may still change (k) and the committed footholds F[..k+1];
from cycle k on the new footholds and gaits are planned, and the first free foothold F[k+2] (its swing lifts
after the announcement) is moved so that the new plan's divergent component at the start of cycle k is the
running one's -- the stepping-point control above, applied once: the reference before the announcement is
the old walk's, to rounding.

Support bookkeeping for the whole-body controller: the stance foot is the one on F[c+1]
until the end of the double support, then the one on F[c+2]; during the double support the
"swing" task holds the landed sole on F[c+2].
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, fields, replace
from typing import Sequence

import numpy as np

from acceldrive.gait.biped import LEFT, RIGHT
from acceldrive.gait.errors import (InvalidParameter, SpeedBeyondLimit, StrideBeyondReach, require_finite,
                                   require_positive)
from acceldrive.gait.stepping import ManipulableLimits, swing_tip_cycle
from acceldrive.gait.vsp import (VspCycleCoeffs, steady_lateral_apex_m, steady_sagittal_mid_velocity_m_s,
                                 vsp_cycle_coeffs, vsp_cycle_state)
from acceldrive.gait.wholebody import TaskRef


@dataclass(frozen=True)
class WalkParams:
    """Walking parameters (SI).  Periods and swing height of section 2.5.4's 2-D experiment."""

    t_single_s: float = 1.0
    t_double_s: float = 1.0
    h_g_m: float = 0.53  # COG height (knees bent about 1 rad on the Table 2.1 model)
    vsp_depth_m: float = 0.27  # d: pendulum height h_g + d = 0.80 m
    stride_m: float = 0.10  # one foothold to the next, along y
    half_width_m: float = 0.09  # feet at +-b, under the hips (0.18 m apart)
    swing_height_m: float = 0.08
    #: convergence back to the desired footholds (the role of 2.30's gain): the divergent-component
    #: target is biased by -k_tr x (offset of the last fixed foothold) [m/m].  0 keeps the shifted
    #: line; 0.1 suits 0.6 s + 0.2 s cycles (29 mm -> 3 mm in 6 steps), 0.008 the 1 s + 1 s cycle
    #: (153 mm -> 16 mm in 10 steps); larger values oscillate and then diverge (tested).
    k_tr_1_s: float = 0.0
    stride_max_m: float = 0.25
    width_min_m: float = 0.10
    width_max_m: float = 0.40
    #: each swing lifts off this long before the planned single support and lands this long after it
    #: (stepping.swing_tip_cycle; 0 in the thesis); the stance changes over at the lift-off
    swing_overlap_s: float = 0.0
    #: lift then move (stepping.swing_tip): the first and the last this long of each swing are vertical only;
    #: 0 in the thesis.  The obstacle plan's orbital margin (2.62) follows it (obstacle.orbital_margin_m)
    swing_lift_s: float = 0.0

    @property
    def h_m(self) -> float:
        return self.h_g_m + self.vsp_depth_m

    @property
    def t_cycle_s(self) -> float:
        return self.t_single_s + self.t_double_s


#: the WalkParams fields a cycle may have of its own (module docstring, "Per-cycle gait"); every other field is
#: one value for the whole walk
CYCLE_FIELDS = ("t_double_s", "swing_height_m", "swing_lift_s")


@dataclass
class CyclePlan:
    """One walking cycle: start state relative to the VSP F[c+1] and the VSP displacement."""

    r0_m: np.ndarray  # (2,) x, y
    v0_m_s: np.ndarray
    delta_m: np.ndarray  # F[c+2] - F[c+1]
    degraded: bool = False
    message: str = ""
    #: landing foot redirected in mid-swing: (t_from_s, t_to_s, offset_m) -- the swing of (2.56)
    #: toward the old F[c+2] plus offset x (10 s^3 - 15 s^4 + 6 s^5), s = (tau - t_from)/(t_to - t_from)
    redirect: tuple[float, float, np.ndarray] | None = None


@dataclass
class WalkSample:
    """Reference at one instant."""

    task: TaskRef
    stance: int
    cycle: int
    tau_s: float
    double_support: bool
    vsp_m: np.ndarray  # (2,)
    zmp_ref_m: np.ndarray  # (2,)
    stance_sole_m: np.ndarray  # (3,) foothold of the stance foot
    other_sole_m: np.ndarray  # (3,) foothold the other foot is on (DS) or heading to


class VspWalker:
    """Plans footholds and COG/swing references for ``n_cycles`` cycles of straight walking."""

    def __init__(self, params: WalkParams | None = None, n_cycles: int = 6,
                 limits: ManipulableLimits | None = None) -> None:
        """``limits`` (e.g. :meth:`ManipulableLimits.from_torque` of the biped model): if given, a gait
        whose planned COG speed exceeds r'_max (2.40) on an axis is refused with SpeedBeyondLimit."""
        p = params or WalkParams()
        require_positive("stride_max_m", p.stride_max_m, "m")
        if n_cycles < 1:
            raise InvalidParameter(f"n_cycles must be >= 1, got {n_cycles}")
        if not 0.0 <= p.stride_m <= p.stride_max_m:
            raise StrideBeyondReach(f"stride {p.stride_m} m is beyond the reach: allowed 0..{p.stride_max_m} m")
        if not p.width_min_m <= 2.0 * p.half_width_m <= p.width_max_m:
            raise StrideBeyondReach(f"step width {2 * p.half_width_m} m outside [{p.width_min_m}, {p.width_max_m}] m")
        self.p = p
        self.n_cycles = n_cycles
        self._set_gaits([p] * n_cycles)
        n_f = n_cycles + 3
        self.footholds = np.array([self.nominal_foothold(k) for k in range(n_f)])
        self.cycles: list[CyclePlan] = []
        r0, v0 = self.nominal_start(0)
        self.cycles.append(CyclePlan(r0, v0, self.footholds[2] - self.footholds[1]))
        for c in range(n_cycles - 1):
            self._plan_next(c)
        if limits is not None:
            self.check_speed(limits)

    def check_speed(self, limits: ManipulableLimits) -> np.ndarray:
        """Peak planned COG speed per axis over one nominal cycle [m/s]; SpeedBeyondLimit if above r'_max."""
        p = self.p
        r0, v0 = self.nominal_start(0)
        t = np.linspace(0.0, p.t_cycle_s, 401)
        _, v, _, _ = vsp_cycle_state(r0[:, None], v0[:, None], (self.footholds[2] - self.footholds[1])[:, None],
                                     p.t_single_s, p.t_double_s, p.h_m, t[None, :])
        peak = np.abs(v).max(axis=1)
        for i, ax in enumerate("xy"):
            if peak[i] > limits.v_max_m_s[i]:
                raise SpeedBeyondLimit(f"planned COG speed {peak[i]:.3f} m/s on axis {ax} is beyond the manipulable "
                                       f"limit r'_max = {limits.v_max_m_s[i]:.3f} m/s (2.40); lengthen the cycle "
                                       f"or shorten the stride")
        return peak

    # ---------------------------------------------------------------- per-cycle gait
    def _set_gaits(self, gaits: list[WalkParams]) -> None:
        """The gait of every cycle: coefficients of (2.53-2.55), start times, nominal apex and v_mid."""
        p = self.p
        self.gaits = gaits
        by_td: dict[float, VspCycleCoeffs] = {}
        for g in gaits:
            if g.t_double_s not in by_td:
                by_td[g.t_double_s] = vsp_cycle_coeffs(p.t_single_s, g.t_double_s, p.h_m)
        self._coeffs = [by_td[g.t_double_s] for g in gaits]
        td = np.array([g.t_double_s for g in gaits])
        self._uniform = bool(np.all(td == p.t_double_s))
        # c T_cycle plus the accumulated changes of the double support (exactly c T_cycle for one timing)
        self._t_start = np.arange(len(gaits) + 1) * p.t_cycle_s + np.concatenate([[0.0], np.cumsum(td - p.t_double_s)])
        self._v_mid = [steady_sagittal_mid_velocity_m_s(p.stride_m, k) for k in self._coeffs]
        self._apex = [abs(steady_lateral_apex_m(2.0 * p.half_width_m, k)) for k in self._coeffs]

    def gait(self, c: int) -> WalkParams:
        """Gait of cycle c (clipped to the planned cycles): its double support and the swing landing in it."""
        return self.gaits[min(max(c, 0), self.n_cycles - 1)]

    def cycle_coeffs(self, c: int) -> VspCycleCoeffs:
        """(2.53-2.55)'s end-of-cycle map of cycle c (clipped to the planned cycles)."""
        return self._coeffs[min(max(c, 0), self.n_cycles - 1)]

    def cycle_start_s(self, c: int) -> float:
        """Walker time at which cycle c (0..n_cycles) starts (the middle of the single support on F[c+1])."""
        if not 0 <= c <= self.n_cycles:
            raise InvalidParameter(f"cycle {c} outside 0..{self.n_cycles}")
        return float(self._t_start[c])

    def cycle_index(self, t_s: float, eps: float = 0.0) -> int:
        """Index of the cycle running at walker time t + eps T_cycle (eps: a rounding tolerance in cycles),
        not clipped: < 0 before cycle 0, n_cycles after the last one."""
        if self._uniform:  # one timing: floor(t / T_cycle), as before the per-cycle gait (bit for bit)
            return int(math.floor(t_s / self.p.t_cycle_s + eps))
        return int(np.searchsorted(self._t_start, t_s + eps * self.p.t_cycle_s, side="right")) - 1

    def cycle_at(self, t_s: float) -> tuple[int, float]:
        """The cycle running at walker time t (clipped to 0..n_cycles-1) and the time into it."""
        c = min(max(self.cycle_index(t_s), 0), self.n_cycles - 1)
        return c, t_s - float(self._t_start[c])

    @staticmethod
    def cycle_gaits(params: WalkParams, cycle_params: Sequence[WalkParams] | None, n_cycles: int,
                      first: int = 0) -> list[WalkParams]:
        """``cycle_params`` for the cycles first, first+1, ..., ``params`` for the ones after; refused
        (InvalidParameter naming the entry and field) if an entry differs from params outside CYCLE_FIELDS
        or has a double support, swing height or lift the swing cannot have."""
        cps = list(cycle_params or ())
        if len(cps) > n_cycles - first:
            raise InvalidParameter(f"cycle_params has {len(cps)} entries, the walk has {n_cycles - first} cycles "
                                   f"from cycle {first}")
        for i, g in enumerate(cps):
            if not isinstance(g, WalkParams):
                raise InvalidParameter(f"cycle_params[{i}] must be a WalkParams, got {type(g).__name__}")
            for f in fields(WalkParams):
                if f.name not in CYCLE_FIELDS and getattr(g, f.name) != getattr(params, f.name):
                    raise InvalidParameter(f"cycle_params[{i}].{f.name} = {getattr(g, f.name)} differs from the "
                                           f"walk's {getattr(params, f.name)}: only {', '.join(CYCLE_FIELDS)} may "
                                           "change from one cycle to the next")
            require_positive(f"cycle_params[{i}].t_double_s", g.t_double_s, "s")
            if not 2.0 * g.swing_overlap_s < g.t_double_s:
                raise InvalidParameter(f"cycle_params[{i}].t_double_s = {g.t_double_s} s must be longer than twice "
                                       f"the swing overlap {g.swing_overlap_s} s")
            require_positive(f"cycle_params[{i}].swing_height_m", g.swing_height_m, "m")
            require_finite(f"cycle_params[{i}].swing_lift_s", g.swing_lift_s)
            t_swing = g.t_single_s + 2.0 * g.swing_overlap_s
            if not 0.0 <= g.swing_lift_s < t_swing / 2.0:
                raise InvalidParameter(f"cycle_params[{i}].swing_lift_s = {g.swing_lift_s} s must be in [0, "
                                       f"{t_swing / 2.0}) s (half the swing)")
        return cps + [params] * (n_cycles - first - len(cps))

    # ---------------------------------------------------------------- nominal gait
    def side(self, k: int) -> float:
        """+1 for the right foot (even k), -1 for the left."""
        return 1.0 if k % 2 == 0 else -1.0

    def nominal_foothold(self, k: int) -> np.ndarray:
        return np.array([self.side(k) * self.p.half_width_m, (k - 1) * self.p.stride_m])

    def nominal_start(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """Desired state at the start of cycle c, relative to the VSP F[c+1]: over the foot
        along y at v_mid, at the lateral apex (inside of the foot) with zero lateral velocity
        (the steady gait of cycle c's timing)."""
        s = self.side(c + 1)
        j = min(max(c, 0), self.n_cycles - 1)
        return np.array([-s * self._apex[j], 0.0]), np.array([0.0, self._v_mid[j]])

    # ---------------------------------------------------------------- stepping-point control
    def _plan_next(self, c: int) -> None:
        """Fix F[c+3] from the state at the start of cycle c (2.30), and the start state of c+1."""
        cp = self.cycles[c]
        k = self.cycle_coeffs(c)
        # predicted state at the start of cycle c+1, relative to F[c+2]
        r1 = k.crr * cp.r0_m + k.crv * cp.v0_m_s + k.br * cp.delta_m - cp.delta_m
        v1 = k.cvr * cp.r0_m + k.cvv * cp.v0_m_s + k.bv * cp.delta_m
        x_vsp = self.footholds[c + 2]
        r_cmd, v_cmd = self.nominal_start(c + 2)
        w = k.omega_rad_s
        # divergent component r + r'/w at the next mid single support, relative to F[c+3]:
        # xi' = (a_r + a_v/w) + (b_r - 1 + b_v/w) Delta  with a_* the response to (r1, v1) over cycle c+1
        k1 = self.cycle_coeffs(c + 1)
        a_r = k1.crr * r1 + k1.crv * v1
        a_v = k1.cvr * r1 + k1.cvv * v1
        # converge gradually to the desired footholds (the role of 2.30's gain): bias the
        # divergent-component target against the offset of the last fixed foothold
        xi_cmd = r_cmd + v_cmd / w - self.p.k_tr_1_s * (x_vsp - self.nominal_foothold(c + 2))
        delta = (xi_cmd - a_r - a_v / w) / (k1.br - 1.0 + k1.bv / w)
        lim, msg = self._limit(delta, c + 3)
        self.footholds[c + 3] = x_vsp + lim
        self.cycles.append(CyclePlan(r1, v1, lim, degraded=bool(msg), message=msg))

    def _limit(self, delta: np.ndarray, k: int) -> tuple[np.ndarray, str]:
        p = self.p
        out = delta.copy()
        s = self.side(k)  # the landing foot's side: delta_x must point that way
        wx = np.clip(s * delta[0], p.width_min_m, p.width_max_m)
        out[0] = s * wx
        out[1] = np.clip(delta[1], 0.0, p.stride_max_m)
        msg = ""
        if np.any(np.abs(out - delta) > 1e-12):
            msg = (f"foothold {k}: displacement ({delta[0]:.3f}, {delta[1]:.3f}) m limited to ({out[0]:.3f}, "
                   f"{out[1]:.3f}) m (width {p.width_min_m}..{p.width_max_m} m, stride 0..{p.stride_max_m} m)")
        return out, msg

    def replan(self, c: int, r0_m: np.ndarray, v0_m_s: np.ndarray) -> None:
        """Replace cycle c's start state by a measured one (relative to F[c+1]) and replan the
        footholds after it (2.4.1: passive to the disturbance, the stepping points absorb it)."""
        if not 0 <= c < self.n_cycles:
            raise InvalidParameter(f"cycle {c} outside 0..{self.n_cycles - 1}")
        self.cycles[c].r0_m = np.asarray(r0_m, dtype=float)
        self.cycles[c].v0_m_s = np.asarray(v0_m_s, dtype=float)
        del self.cycles[c + 1:]
        for cc in range(c, self.n_cycles - 1):
            self._plan_next(cc)

    def replan_at(self, t_s: float, cog_xy_m: np.ndarray, cog_v_xy_m_s: np.ndarray,
                  min_redirect_s: float = 0.1) -> int:
        """Replan from a COG state measured at any time t (2.4.1): the running cycle's start
        state is chosen so that (2.53-2.55) pass exactly through the measured state at t (the
        reference becomes passive to the disturbance: no correction is commanded against it),
        and the footholds after it are replanned.  If the landing foot is still in the air (more
        than ``min_redirect_s`` before it lands) it is redirected too, with a quintic blend that
        keeps the swing's position, velocity and acceleration continuous.  In the second half of a
        cycle (after the double support) the foot landing on F[c+3] is in the air: that is cycle c+1
        before its mid single support, handled as such.  Returns the cycle, or -1 when declined: from
        ``min_redirect_s`` before a landing to the end of the double support no foot is in the air
        to take the disturbance (replanned then, only the steps after the next one would move, each
        delayed by a cycle, so the divergent mode would grow about e^(w T) times before they act)."""
        p = self.p
        if self.declines_replan_at(t_s, min_redirect_s):
            return -1
        c, tau = self.cycle_at(t_s)
        ds_end = p.t_single_s / 2.0 + self.gaits[c].t_double_s
        if tau > ds_end and c + 1 < self.n_cycles:
            # the foot landing on F[c+3] is in the air and the VSP rests on F[c+2]: this is cycle c+1
            # before its mid single support (tau < 0 there), where its landing foot can be redirected.
            # The rest of cycle c follows the same pendulum about F[c+2]: it passes through the state too.
            self.cycles[c].r0_m, self.cycles[c].v0_m_s = self._start_through(c, tau, cog_xy_m, cog_v_xy_m_s)
            c, tau = c + 1, tau - self.gaits[c].t_cycle_s
        k = self.cycle_coeffs(c)
        w = k.omega_rad_s
        cp = self.cycles[c]
        r0, v0 = self._start_through(c, tau, cog_xy_m, cog_v_xy_m_s)
        t_land = p.t_single_s / 2.0 + p.swing_overlap_s
        if tau < t_land - min_redirect_s and cp.redirect is None:
            # the landing foot is still in the air: move it (2.4.1, "l_ch is also replanned") so
            # that the divergent component at the next mid single support is the nominal one
            a_r = k.crr * r0 + k.crv * v0
            a_v = k.cvr * r0 + k.cvv * v0
            r_cmd, v_cmd = self.nominal_start(c + 1)
            delta = (r_cmd + v_cmd / w - a_r - a_v / w) / (k.br - 1.0 + k.bv / w)
            lim, msg = self._limit(delta, c + 2)
            off = lim - cp.delta_m
            self.footholds[c + 2] = self.footholds[c + 1] + lim
            cp.delta_m = lim
            cp.redirect = (tau, t_land, off)
            cp.degraded, cp.message = bool(msg), msg
        self.replan(c, r0, v0)
        return c

    def declines_replan_at(self, t_s: float, min_redirect_s: float = 0.1) -> bool:
        """Whether :meth:`replan_at` declines at walker time t: in the double support (the VSP moves between
        the feet) or within ``min_redirect_s`` before a landing no foot can take the disturbance before the
        next one lifts (the caller may retry)."""
        p = self.p
        c, tau = self.cycle_at(t_s)
        ds_end = p.t_single_s / 2.0 + self.gaits[c].t_double_s
        return p.t_single_s / 2.0 + p.swing_overlap_s - min_redirect_s <= tau <= ds_end

    def stepping_alone(self, t_s: float, cog_xy_m: np.ndarray, cog_v_xy_m_s: np.ndarray
                       ) -> tuple[int, float, float] | None:
        """What taking all of a COG state measured at walker time t by stepping asks (:meth:`replan_at` on a
        copy, the width limits lifted): (k, nominal width, asked width) of the landing foot redirected onto
        F[k], the widths its lateral step signed to its own side (negative: the legs cross); None when
        replan_at declines.  This walker is unchanged."""
        if self.declines_replan_at(t_s):
            return None
        trial = copy.deepcopy(self)
        trial.p = replace(trial.p, width_min_m=-5.0, width_max_m=5.0)
        k = trial.replan_at(t_s, cog_xy_m, cog_v_xy_m_s) + 2  # replan_at's cycle c lands on F[c+2]
        side = self.side(k)
        return (k, side * float(self.footholds[k][0] - self.footholds[k - 1][0]),
                side * float(trial.footholds[k][0] - trial.footholds[k - 1][0]))

    def _start_through(self, c: int, tau_s: float, cog_xy_m: np.ndarray,
                       cog_v_xy_m_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start state of cycle c (relative to F[c+1]) whose (2.53-2.55) pass through the absolute COG
        state at tau into the cycle: the response to the VSP motion alone removed, the homogeneous
        part inverted (det = 1)."""
        p = self.p
        w = self.cycle_coeffs(c).omega_rad_s
        gr, gv, _, _ = vsp_cycle_state(0.0, 0.0, self.cycles[c].delta_m, p.t_single_s, self.gaits[c].t_double_s, p.h_m,
                                       tau_s)
        r_t = np.asarray(cog_xy_m, dtype=float) - self.footholds[c + 1] - gr
        v_t = np.asarray(cog_v_xy_m_s, dtype=float) - gv
        ch, sh = math.cosh(w * tau_s), math.sinh(w * tau_s)
        return ch * r_t - sh / w * v_t, -w * sh * r_t + ch * v_t

    # ---------------------------------------------------------------- given footholds
    @classmethod
    def from_footholds(cls, footholds_m: np.ndarray, params: WalkParams | None = None,
                       tail_cycles: int = 3, cycle_params: Sequence[WalkParams] | None = None) -> "VspWalker":
        """Walker over a given foothold sequence F[0..K-1] (e.g. from
        :func:`~acceldrive.gait.obstacle.plan_footholds`), F[0] the foot swinging at t = 0 and F[1]
        the support.  The sequence is extended by ``tail_cycles`` nominal strides.

        ``cycle_params``: the gait of cycles 0, 1, ... (the walk has K + tail_cycles - 2 cycles; the ones
        after the sequence, and the tail, walk at ``params``): its double support and the swing that lands
        in it (on F[c+2]); they may differ from ``params`` only in CYCLE_FIELDS (module docstring).

        The COG plan is the bounded solution of (2.53-2.55) for this VSP motion: the divergent
        component xi = r + r'/w is integrated backward from the nominal gait at the end,
        xi_0 = e^{-w Tc} (xi_next + Delta) + w int_0^Tc e^{-w s} u(s) ds (each cycle's Tc and u), and the
        convergent one eta = r - r'/w forward from the nominal start; r0 = (xi + eta)/2, r0' = w (xi - eta)/2."""
        p = params or WalkParams()
        F = np.asarray(footholds_m, dtype=float)
        if F.ndim != 2 or F.shape[1] != 2 or F.shape[0] < 4:
            raise InvalidParameter(f"footholds must be a (K >= 4, 2) array of (x, y) [m], got shape {F.shape}")
        steps = np.diff(F, axis=0)
        for i, d in enumerate(steps):
            if d[1] < -1e-12 or d[1] > p.stride_max_m + 1e-12 or not (
                    p.width_min_m - 1e-12 <= abs(d[0]) <= p.width_max_m + 1e-12):
                raise StrideBeyondReach(f"foothold {i + 1}: step ({d[0]:.3f}, {d[1]:.3f}) m outside the reach "
                                        f"(width {p.width_min_m}..{p.width_max_m} m, stride 0..{p.stride_max_m} m)")
        tail = [F[-1] + np.array([F[-2][0] - F[-1][0], (j + 1) * p.stride_m]) if j % 2 == 0
                else F[-1] + np.array([0.0, (j + 1) * p.stride_m]) for j in range(tail_cycles + 1)]
        F = np.vstack([F, tail])
        self = cls.__new__(cls)
        self.p = p
        self.n_cycles = F.shape[0] - 3
        self._set_gaits(cls.cycle_gaits(p, cycle_params, self.n_cycles))
        self.footholds = F
        self.cycles = []
        r_n, v_n = self.nominal_start(0)
        self._solve_bounded(0, r_n - v_n / self.cycle_coeffs(0).omega_rad_s)
        return self

    def _xi_backward(self) -> list[np.ndarray]:
        """The bounded divergent component xi at the start of every cycle (relative to F[c+1])."""
        w = self.cycle_coeffs(0).omega_rad_s
        # nominal relative xi at the end: sway apex inside the foot, over it along y (the last cycle's gait)
        s_end = 1.0 if (self.n_cycles + 1) % 2 == 0 else -1.0
        xi = np.array([-s_end * self._apex[-1], self._v_mid[-1] / w])
        xis: list[np.ndarray] = [xi] * self.n_cycles
        for c in range(self.n_cycles - 1, -1, -1):
            e, g_xi = self._xi_step(c)
            delta = self.footholds[c + 2] - self.footholds[c + 1]
            xi = e * (xi + delta) + g_xi * delta
            xis[c] = xi
        return xis

    def _solve_bounded(self, c0: int, eta0: np.ndarray) -> None:
        """Cycles c0.. of the bounded COG plan: xi backward from the end, eta = r - r'/w forward from
        ``eta0`` at the start of cycle c0 (``self.cycles`` keeps the cycles before c0)."""
        p = self.p
        w = self.cycle_coeffs(0).omega_rad_s
        xis = self._xi_backward()
        eta = eta0
        del self.cycles[c0:]
        for c in range(c0, self.n_cycles):
            delta = self.footholds[c + 2] - self.footholds[c + 1]
            r0, v0 = (xis[c] + eta) / 2.0, w * (xis[c] - eta) / 2.0
            self.cycles.append(CyclePlan(r0, v0, delta))
            r, v, _, _ = vsp_cycle_state(r0, v0, delta, p.t_single_s, self.gaits[c].t_double_s, p.h_m,
                                         self._coeffs[c].t_cycle_s)
            eta = (r - v / w) - delta

    def continued(self, k: int, footholds_m: np.ndarray, cycle_params: Sequence[WalkParams] | None = None,
                  tail_cycles: int = 3) -> "VspWalker":
        """This walk up to the start of cycle k, then new footholds and gaits (module docstring, "Announcement").

        ``footholds_m``: F[0..K-1] with F[0..k+1] this walker's (committed: the landing on F[k+1] happens in
        cycle k-1); ``cycle_params``: the gaits of cycles k, k+1, ... (as in from_footholds; the cycles before k
        keep this walker's).  The first free foothold F[k+2] is moved so that the divergent component of the
        new plan at the start of cycle k is this walker's; the cycles before k are this walker's (same start
        states, VSP motion and timing), so the COG reference before the start of cycle k is unchanged, and
        every reference before the swing to F[k+2] lifts off (after the double support of cycle k-1).  Refused:
        k outside 1..n_cycles-1, a committed foothold changed, fewer than two footholds after them, the moved
        foothold beyond the reach (StrideBeyondReach)."""
        F = np.array(footholds_m, dtype=float)
        if not 1 <= k < self.n_cycles:
            raise InvalidParameter(f"continued from cycle {k}: this walk has cycles 1..{self.n_cycles - 1} to continue "
                                   "from")
        if F.ndim != 2 or F.shape[1] != 2 or F.shape[0] < k + 4:
            raise InvalidParameter(f"footholds must be a (K >= {k + 4}, 2) array of (x, y) [m] (the committed "
                                   f"F[0..{k + 1}] and at least two after them), got shape {F.shape}")
        moved = np.flatnonzero(np.any(np.abs(F[:k + 2] - self.footholds[:k + 2]) > 1e-12, axis=1))
        if moved.size:
            i = int(moved[0])
            raise InvalidParameter(f"foothold {i} ({F[i][0]:.3f}, {F[i][1]:.3f}) m differs from the committed "
                                   f"({self.footholds[i][0]:.3f}, {self.footholds[i][1]:.3f}) m: only F[{k + 2}] on "
                                   f"may change when continuing from cycle {k}")
        F[:k + 2] = self.footholds[:k + 2]
        n_new = F.shape[0] + tail_cycles - 2
        gaits = self.gaits[:k] + self.cycle_gaits(self.p, cycle_params, n_new, k)
        new = VspWalker.from_footholds(F, self.p, tail_cycles, gaits)
        cp = self.cycles[k]
        w = self.cycle_coeffs(k).omega_rad_s
        xi_run = cp.r0_m + cp.v0_m_s / w  # this walk's divergent component at the start of cycle k
        # xi_k of the new plan is linear in F[k+2] (Delta_k grows by the move, Delta_k+1 shrinks by it):
        # d xi_k = (G_k - E_k G_k+1) move, with xi_c = E_c xi_c+1 + G_c Delta_c, G_c = E_c + g_c (_xi_step)
        (e_k, vsp_k), (e_k1, vsp_k1) = new._xi_step(k), new._xi_step(k + 1)
        gain = (e_k + vsp_k) - e_k * (e_k1 + vsp_k1)
        move = (xi_run - new._xi_backward()[k]) / gain
        F[k + 2] = F[k + 2] + move
        new = VspWalker.from_footholds(F, self.p, tail_cycles, gaits)
        new.cycles[:k] = [replace(c, r0_m=c.r0_m.copy(), v0_m_s=c.v0_m_s.copy(), delta_m=c.delta_m.copy())
                          for c in self.cycles[:k]]
        new._solve_bounded(k, cp.r0_m - cp.v0_m_s / w)
        changed = [f for f in CYCLE_FIELDS if getattr(new.gaits[k], f) != getattr(self.gaits[k], f)]
        what = ", ".join(f"{f} {getattr(new.gaits[k], f)} (was {getattr(self.gaits[k], f)})" for f in changed)
        new.cycles[k].message = (f"cycle {k} on replanned: foothold {k + 2} moved ({move[0]:+.4f}, {move[1]:+.4f}) m "
                                 "to continue the running divergent component" + (f"; {what}" if what else ""))
        return new

    def _xi_step(self, c: int) -> tuple[float, float]:
        """(E_c, g_c) of the backward step xi_c = E_c (xi_c+1 + Delta_c) + g_c Delta_c over cycle c: E_c = e^{-w Tc}
        and g_c = w int_0^Tc e^{-w s} u(s) ds / Delta_c, the VSP moving through the double support."""
        p = self.p
        w = self.cycle_coeffs(c).omega_rad_s
        td = self.gaits[c].t_double_s
        t1, tc = p.t_single_s / 2.0, self._coeffs[c].t_cycle_s
        t2 = t1 + td
        return math.exp(-w * tc), (math.exp(-w * t1) / (w * td) * (1.0 - math.exp(-w * td) * (1.0 + w * td))
                                   + math.exp(-w * t2) - math.exp(-w * tc))

    # ---------------------------------------------------------------- references
    @property
    def duration_s(self) -> float:
        return float(self._t_start[self.n_cycles])

    def cog_state(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, float]:
        """Absolute horizontal COG (p, v, a), VSP, cycle index and time into the cycle."""
        p = self.p
        c, tau = self.cycle_at(t_s)
        cp = self.cycles[c]
        r, v, a, u = vsp_cycle_state(cp.r0_m, cp.v0_m_s, cp.delta_m, p.t_single_s, self.gaits[c].t_double_s, p.h_m,
                                     tau)
        base = self.footholds[c + 1]
        return base + r, v, a, base + u, c, tau

    def sample(self, t_s: float) -> WalkSample:
        """Task references, stance foot and ZMP reference at time t."""
        p = self.p
        pos, vel, acc, u, c, tau = self.cog_state(t_s)
        F = self.footholds
        cp = self.cycles[c]
        g = self.gaits[c]
        ov = p.swing_overlap_s
        ds_end = p.t_single_s / 2.0 + g.t_double_s
        lift = ds_end - ov  # same boundary as swing_tip_cycle (2.56): the stance changes at the lift-off
        # a redirected landing (replan_at): this cycle's landing on F[c+2], or in the second half the
        # next cycle's on F[c+3] when that was redirected before this cycle ended
        red, tau_red = (cp.redirect, tau) if tau <= lift else (
            (self.cycles[c + 1].redirect, tau - g.t_cycle_s) if c + 1 < self.n_cycles else (None, tau))
        l_land = F[c + 2] if cp.redirect is None else F[c + 2] - cp.redirect[2]
        l_next = F[c + 3] if red is None or tau <= lift else F[c + 3] - red[2]
        gs = g if tau <= lift else self.gait(c + 1)  # the swing in the air uses the gait of the cycle it lands in
        sw = swing_tip_cycle(tau, F[c], l_land, F[c + 1], l_next, p.t_single_s, g.t_double_s, gs.swing_height_m, ov,
                             gs.swing_lift_s)
        if red is not None:
            t0, t1, off = red
            sg = min(max((tau_red - t0) / (t1 - t0), 0.0), 1.0)
            b = sg ** 3 * (10.0 - 15.0 * sg + 6.0 * sg * sg)
            bd = 30.0 * sg * sg * (1.0 - sg) ** 2 / (t1 - t0) if 0.0 < sg < 1.0 else 0.0
            bdd = 60.0 * sg * (1.0 - sg) * (1.0 - 2.0 * sg) / (t1 - t0) ** 2 if 0.0 < sg < 1.0 else 0.0
            sw = type(sw)(sw.pos_m + off * b, sw.vel_m_s + off * bd, sw.acc_m_s2 + off * bdd, sw.h_m, sw.hd_m_s,
                          sw.hdd_m_s2)
        in_ds = p.t_single_s / 2.0 <= tau <= ds_end
        k_st = c + 1 if tau <= lift else c + 2
        k_other = c + 2 if tau <= lift else c + 3
        stance = RIGHT if k_st % 2 == 0 else LEFT
        task = TaskRef(cog_p_m=np.array([pos[0], pos[1], p.h_g_m]), cog_v_m_s=np.array([vel[0], vel[1], 0.0]),
                       cog_a_m_s2=np.array([acc[0], acc[1], 0.0]),
                       swing_p_m=np.array([sw.pos_m[0], sw.pos_m[1], sw.h_m]),
                       swing_v_m_s=np.array([sw.vel_m_s[0], sw.vel_m_s[1], sw.hd_m_s]),
                       swing_a_m_s2=np.array([sw.acc_m_s2[0], sw.acc_m_s2[1], sw.hdd_m_s2]))
        zmp = u + p.vsp_depth_m / p.h_m * (pos - u)
        return WalkSample(task=task, stance=stance, cycle=c, tau_s=tau, double_support=in_ds, vsp_m=u, zmp_ref_m=zmp,
                          stance_sole_m=np.array([F[k_st][0], F[k_st][1], 0.0]),
                          other_sole_m=np.array([F[k_other][0], F[k_other][1], 0.0]))

    @property
    def messages(self) -> list[str]:
        return [cp.message for cp in self.cycles if cp.message]
