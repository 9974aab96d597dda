"""Linear inverted pendulum mode about a supporting point (thesis 2.2.2, eq. 2.2-2.16).

All vectors are horizontal: 2-vectors (x lateral, y travel) or scalars per axis;
every function is elementwise, so a (2,) array or a float both work.

    (2.2)   r'' = (g/h) r,        w = sqrt(g/h)  [rad/s],  r = COG - supporting point
    (2.3)   r(t)  = (r0 - r0'/w)/2 e^{-wt} + (r0 + r0'/w)/2 e^{wt}
    (2.4)   r'(t) = (r0' - w r0)/2 e^{-wt} + (r0' + w r0)/2 e^{wt}
    (2.5-6) r_ch-, r'_ch- = (2.3), (2.4) at t = t_ch
    (2.7-9) x_ch = r_ch- + l0 ;  r_ch+ = x_ch - l_ch ;  r'_ch+ = r'_ch-
    (2.10-13) the same closed form about l_ch after the changeover, in absolute x_n
    (2.14)  l_ch from a desired position x_n at tau = t - t_ch after the changeover
    (2.15)  l_ch from a desired velocity x'_n at tau
    (2.16)  step period of steady lateral sway

How the printed equations are read (each checked by a test against 2.12/2.13
or against numerical integration of 2.2):

* (2.14) as printed, l = x_ch + (x'_ch sinh(w tau)/w - x_n)/cosh(w tau), does not
  satisfy (2.12).  Solving (2.12) for l gives
      l_ch = x_ch + (x_ch - x_n + x'_ch sinh(w tau)/w) / (cosh(w tau) - 1),
  i.e. the printed denominator lacks the "-2" of e^{-w tau} + e^{w tau} - 2 and x_n
  is read relative to x_ch.  We implement the form solved from (2.12).
* (2.15) as printed gives a velocity of -x'_n when substituted into (2.13) (the
  sign of its x'_n term).  Solving (2.13) for l gives
      l_ch = x_ch + (x'_ch cosh(w tau) - x'_n) / (w sinh(w tau)),
  which we implement.
* (2.16) as printed, T = -2 sqrt(h/g) ln(...), is negative for the lateral sway it
  describes (r0x and r0x' of opposite sign at the step).  The period after which
  r returns to r0 (x of x_ch constant, the sway mirrored about the support foot) is
      T = sqrt(h/g) ln((r0x - r0x'/w) / (r0x + r0x'/w)),
  which is what we implement (the printed factor -2 would be minus two steps).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acceldrive.gait.errors import InvalidParameter, require_finite, require_positive
from acceldrive.gait.params import G_M_S2

ArrayLike = float | np.ndarray


def omega_rad_s(h_m: float, g_m_s2: float = G_M_S2) -> float:
    """Natural frequency sqrt(g/h) of the pendulum [rad/s] (eq. 2.2)."""
    require_positive("pendulum height h_m", h_m, "m")
    require_positive("gravity g_m_s2", g_m_s2, "m/s^2")
    return float(np.sqrt(g_m_s2 / h_m))


def lipm_acc(r_m: ArrayLike, h_m: float, g_m_s2: float = G_M_S2) -> np.ndarray:
    """COG acceleration r'' = (g/h) r [m/s^2] (eq. 2.2)."""
    w = omega_rad_s(h_m, g_m_s2)
    return w * w * np.asarray(r_m, dtype=float)


def lipm_state(r0_m: ArrayLike, v0_m_s: ArrayLike, t_s: ArrayLike, h_m: float,
               g_m_s2: float = G_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """Closed-form (r, r') at time t from (r0, r0') about a fixed support (eq. 2.3, 2.4).

    ``t_s`` may be an array of times (then r0, v0 must broadcast against it)."""
    w = omega_rad_s(h_m, g_m_s2)
    r0 = np.asarray(r0_m, dtype=float)
    v0 = np.asarray(v0_m_s, dtype=float)
    t = np.asarray(t_s, dtype=float)
    em, ep = np.exp(-w * t), np.exp(w * t)
    r = (r0 - v0 / w) / 2.0 * em + (r0 + v0 / w) / 2.0 * ep
    v = (v0 - w * r0) / 2.0 * em + (v0 + w * r0) / 2.0 * ep
    return r, v


@dataclass(frozen=True)
class Changeover:
    """State at a supporting-point changeover (eq. 2.5-2.9), positions in m, velocities in m/s."""

    r_minus_m: np.ndarray  # COG relative to the old supporting point l0 (2.5)
    v_m_s: np.ndarray  # COG velocity, continuous across the changeover (2.6, 2.9)
    x_ch_m: np.ndarray  # absolute COG position (2.7)
    r_plus_m: np.ndarray  # COG relative to the new supporting point l_ch (2.8)


def changeover(r0_m: ArrayLike, v0_m_s: ArrayLike, t_ch_s: float, l0_m: ArrayLike,
               lch_m: ArrayLike, h_m: float, g_m_s2: float = G_M_S2) -> Changeover:
    """Predicted state at the changeover time ``t_ch_s`` (eq. 2.5-2.9)."""
    require_finite("t_ch_s", t_ch_s)
    if t_ch_s < 0.0:
        raise InvalidParameter(f"changeover time t_ch_s must be >= 0 s, got {t_ch_s} s")
    r_m, v = lipm_state(r0_m, v0_m_s, t_ch_s, h_m, g_m_s2)
    x_ch = r_m + np.asarray(l0_m, dtype=float)
    return Changeover(r_minus_m=r_m, v_m_s=v, x_ch_m=x_ch, r_plus_m=x_ch - np.asarray(lch_m, dtype=float))


def future_abs(x_ch_m: ArrayLike, v_ch_m_s: ArrayLike, lch_m: ArrayLike, tau_s: ArrayLike,
               h_m: float, g_m_s2: float = G_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """Absolute COG (x_n, x_n') at tau = t - t_ch after the changeover onto l_ch (eq. 2.12, 2.13)."""
    lch = np.asarray(lch_m, dtype=float)
    r, v = lipm_state(np.asarray(x_ch_m, dtype=float) - lch, v_ch_m_s, tau_s, h_m, g_m_s2)
    return r + lch, v


def _check_tau(tau_s: float) -> None:
    require_finite("tau_s", tau_s)
    if not tau_s > 0.0:
        raise InvalidParameter(f"time after the changeover tau_s must be > 0 s, got {tau_s} s")


def stepping_point_for_position(x_ch_m: ArrayLike, v_ch_m_s: ArrayLike, x_n_m: ArrayLike,
                                tau_s: float, h_m: float, g_m_s2: float = G_M_S2) -> np.ndarray:
    """Stepping point l_ch that brings the COG to x_n at tau after the changeover (eq. 2.14, solved from 2.12)."""
    _check_tau(tau_s)
    w = omega_rad_s(h_m, g_m_s2)
    c, s = np.cosh(w * tau_s), np.sinh(w * tau_s)
    x_ch = np.asarray(x_ch_m, dtype=float)
    return x_ch + (x_ch - np.asarray(x_n_m, dtype=float) + np.asarray(v_ch_m_s, dtype=float) * s / w) / (c - 1.0)


def stepping_point_for_velocity(x_ch_m: ArrayLike, v_ch_m_s: ArrayLike, v_n_m_s: ArrayLike,
                                tau_s: float, h_m: float, g_m_s2: float = G_M_S2) -> np.ndarray:
    """Stepping point l_ch that gives COG velocity x'_n at tau after the changeover (eq. 2.15, solved from 2.13)."""
    _check_tau(tau_s)
    w = omega_rad_s(h_m, g_m_s2)
    c, s = np.cosh(w * tau_s), np.sinh(w * tau_s)
    return np.asarray(x_ch_m, dtype=float) + (np.asarray(v_ch_m_s, dtype=float) * c
                                               - np.asarray(v_n_m_s, dtype=float)) / (w * s)


def stepping_point_convergent(x_ch_m: ArrayLike, v_ch_m_s: ArrayLike, x_cmd_m: ArrayLike, v_cmd_m_s: ArrayLike,
                               k_tr_1_s: float, tau_s: float, h_m: float, g_m_s2: float = G_M_S2) -> np.ndarray:
    """Stepping point whose velocity at tau meets (2.30), x'_n = k_tr (x_cmd - x_n) + x'_cmd, with
    x_n the position (2.12) that this same stepping point produces (implicit form of 2.15 + 2.30):

        y = x_ch - l_ch = [k (x_cmd - x_ch - x'_ch s/w) + x'_cmd - x'_ch c] / (w s + k (c - 1)),
        c = cosh(w tau), s = sinh(w tau);  k = 0 gives (2.15)."""
    _check_tau(tau_s)
    require_finite("k_tr_1_s", k_tr_1_s)
    if k_tr_1_s < 0.0:
        raise InvalidParameter(f"convergence gain k_tr must be >= 0 1/s, got {k_tr_1_s}")
    w = omega_rad_s(h_m, g_m_s2)
    c, s = np.cosh(w * tau_s), np.sinh(w * tau_s)
    x, v = np.asarray(x_ch_m, dtype=float), np.asarray(v_ch_m_s, dtype=float)
    y = (k_tr_1_s * (np.asarray(x_cmd_m, dtype=float) - x - v * s / w) + np.asarray(v_cmd_m_s, dtype=float)
         - v * c) / (w * s + k_tr_1_s * (c - 1.0))
    return x - y


def lateral_step_period_s(r0x_m: float, v0x_m_s: float, h_m: float, g_m_s2: float = G_M_S2) -> float:
    """Step period of steady lateral sway from r0x, r0x' at the step (eq. 2.16, read as in the module note).

    Refused (InvalidParameter) when the COG does not turn back before the support foot,
    i.e. when the state is not a sway (|r0x'|/w >= |r0x| or r0x, r0x' not of opposite sign)."""
    w = omega_rad_s(h_m, g_m_s2)
    num, den = r0x_m - v0x_m_s / w, r0x_m + v0x_m_s / w
    ratio = num / den if den != 0.0 else float("inf")
    if not (np.isfinite(ratio) and ratio > 1.0):
        raise InvalidParameter(
            f"lateral state r0x={r0x_m:.4f} m, r0x'={v0x_m_s:.4f} m/s is not a sway that turns back "
            f"before the support foot (needs opposite signs and |r0x'|/w < |r0x|, w={w:.3f} rad/s)")
    return float(np.log(ratio) / w)


def orbital_energy_J(r_m: ArrayLike, v_m_s: ArrayLike, mass_kg: float, h_m: float,
                     g_m_s2: float = G_M_S2) -> np.ndarray:
    """Virtual energy K + U = M r'^2/2 - M g r^2/(2h) [J] per axis (eq. 2.47, 2.48); constant along 2.3."""
    require_positive("mass_kg", mass_kg, "kg")
    w = omega_rad_s(h_m, g_m_s2)
    r = np.asarray(r_m, dtype=float)
    v = np.asarray(v_m_s, dtype=float)
    return 0.5 * mass_kg * v * v - 0.5 * mass_kg * w * w * r * r
