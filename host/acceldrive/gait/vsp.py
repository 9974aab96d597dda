"""Virtual supporting point (thesis 2.3, eq. 2.17-2.29) and continuous-acceleration
planning with the VSP moving through double support (2.5.1, eq. 2.53-2.55).

VSP and ZMP (Fig. 2-6).  The pendulum stands on the VSP at depth d below the ground
(d > 0 under the ground, d < 0 above it); the pendulum height is h = h_g + d with h_g
the COG height above the ground, so w = sqrt(g/(h_g + d)).

    (2.17)       Z = d/(h_g + d) r                      ZMP relative to the VSP
    (2.18-2.21)  stable COG area: the r for which Z_min <= Z <= Z_max
    (2.22-2.29)  stable VSP depths: the d for which Z stays in [Z_min, Z_max] for every
                 r in [r_min, r_max] (the COG range of the step, Fig. 2-10)

Reading: (2.18-2.21) are the preimage of [Z_min, Z_max] under (2.17).  For d < 0 the
factor d/(h_g + d) is negative, so the bounds swap: (h_g+d)/d Z_max <= r <= (h_g+d)/d Z_min.
The printed (2.20, 2.21) carry an extra minus sign that would make the interval empty
for Z_min < Z_max; we read it as |d| written for d.  d = 0 (VSP on the surface) gives
Z = 0 for every r: stable for any r if Z_min <= 0 <= Z_max.  (2.22-2.29) are
implemented case by case exactly as printed (they follow from (2.17) for h_g + d > 0)
and intersected with h_g + d > 0.

Continuous acceleration (Figs. 2-17, 2-18).  Time t starts at the middle of the current
single support; one walking cycle is the latter half of single support (Ts/2), the double
support (Td) and the former half of the next single support (Ts/2).  The VSP u(t) moves
from the current supporting point (0) to the next one (Delta) with constant velocity
u' = Delta / Td during double support; r is the COG relative to the *current* VSP:

    (2.53)  r_s1(t) = r0 cosh(wt) + r0'/w sinh(wt)                               t < Ts/2
    (2.54)  r_d(t)  = r_s1(t) - u'/w sinh(w(t - Ts/2)) + u'(t - Ts/2)             in DS
    (2.55)  r_s2(t) = r_s1(t) - u'/w sinh(w(t - Ts/2)) + u'/w sinh(w(t - Td - Ts/2)) + u' Td

Reading: (2.54) is printed with "+ u' t"; with that term r would jump by u' Ts/2 at the
start of double support and (2.55) would not continue (2.54).  (2.55)'s "+ u' Td" fixes the
ramp as u'(t - Ts/2), which we use; the result solves r'' = w^2 (r - u(t)) with r, r'
and r'' continuous (checked against numerical integration in tests/gait/test_vsp.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from acceldrive.gait.errors import InvalidParameter, require_finite, require_positive
from acceldrive.gait.lipm import ArrayLike, omega_rad_s
from acceldrive.gait.params import G_M_S2


def _check_heights(h_g_m: float, d_m: float) -> None:
    require_positive("COG height h_g_m", h_g_m, "m")
    require_finite("VSP depth d_m", d_m)
    if not h_g_m + d_m > 0.0:
        raise InvalidParameter(
            f"VSP depth d_m={d_m} m puts the VSP above the COG (h_g_m + d_m = {h_g_m + d_m} m must be > 0)")


def zmp_relative_m(r_m: ArrayLike, h_g_m: float, d_m: float) -> np.ndarray:
    """ZMP relative to the VSP, Z = d/(h_g+d) r [m] (eq. 2.17)."""
    _check_heights(h_g_m, d_m)
    return d_m / (h_g_m + d_m) * np.asarray(r_m, dtype=float)


def cog_stable_interval_m(h_g_m: float, d_m: float, z_min_m: float, z_max_m: float) -> tuple[float, float]:
    """Interval of r (one axis, relative to the VSP) keeping the ZMP in [z_min, z_max] (eq. 2.18-2.21).

    Returns (-inf, inf) for d = 0 when z_min <= 0 <= z_max.  Raises InvalidParameter for an
    empty ZMP range."""
    _check_heights(h_g_m, d_m)
    if not z_min_m <= z_max_m:
        raise InvalidParameter(f"ZMP limits must satisfy z_min <= z_max, got {z_min_m} m > {z_max_m} m")
    if d_m == 0.0:
        if z_min_m <= 0.0 <= z_max_m:
            return (-np.inf, np.inf)
        raise InvalidParameter("VSP on the surface (d = 0) puts the ZMP at the VSP, which is outside "
                               f"[{z_min_m}, {z_max_m}] m")
    k = (h_g_m + d_m) / d_m
    if d_m > 0.0:  # (2.18), (2.19)
        return (k * z_min_m, k * z_max_m)
    return (k * z_max_m, k * z_min_m)  # (2.20), (2.21) read with signed d


def vsp_depth_interval_m(h_g_m: float, r_min_m: float, r_max_m: float,
                         z_min_m: float, z_max_m: float) -> tuple[float, float]:
    """Interval [d_lo, d_hi] of VSP depths for which Z stays in [z_min, z_max] while
    r sweeps [r_min, r_max] (eq. 2.22-2.29, one axis).  Raises InvalidParameter if empty."""
    require_positive("COG height h_g_m", h_g_m, "m")
    for name, v in (("r_min_m", r_min_m), ("r_max_m", r_max_m), ("z_min_m", z_min_m), ("z_max_m", z_max_m)):
        require_finite(name, v)
    if not (r_min_m <= r_max_m and z_min_m <= z_max_m):
        raise InvalidParameter("need r_min <= r_max and z_min <= z_max")
    lo, hi = -h_g_m, np.inf  # h_g + d > 0 (pendulum above the VSP)
    lo_closed = False

    def bound(r: float, z: float, upper_side: bool) -> None:
        # Z <= z (upper_side) or Z >= z: d (r - z) <= h_g z  resp.  d (r - z) >= h_g z
        nonlocal lo, hi, lo_closed
        den = r - z
        if den == 0.0:
            ok = (h_g_m * z >= 0.0) if upper_side else (h_g_m * z <= 0.0)
            if not ok:
                lo, hi = np.inf, -np.inf
            return
        c = h_g_m * z / den
        upper_bound = (den > 0.0) if upper_side else (den < 0.0)
        if upper_bound:
            hi = min(hi, c)  # (2.23), (2.25), (2.27), (2.29)
        elif c >= lo:
            lo, lo_closed = c, True  # (2.22), (2.24), (2.26), (2.28)

    for r in (r_min_m, r_max_m):
        bound(r, z_max_m, True)
        bound(r, z_min_m, False)
    if lo > hi or (lo == hi and not lo_closed):
        raise InvalidParameter(
            f"no VSP depth keeps the ZMP in [{z_min_m}, {z_max_m}] m for r in [{r_min_m}, {r_max_m}] m "
            f"at h_g = {h_g_m} m")
    return (float(lo), float(hi))


@dataclass(frozen=True)
class VspCycleCoeffs:
    """End-of-cycle response: r_e = crr r0 + crv r0' + br Delta, r_e' = cvr r0 + cvv r0' + bv Delta."""

    crr: float
    crv: float
    br: float
    cvr: float
    cvv: float
    bv: float
    omega_rad_s: float
    t_cycle_s: float


def _check_periods(t_single_s: float, t_double_s: float) -> None:
    require_positive("single support period t_single_s", t_single_s, "s")
    require_positive("double support period t_double_s", t_double_s, "s")


def vsp_cycle_coeffs(t_single_s: float, t_double_s: float, h_m: float, g_m_s2: float = G_M_S2) -> VspCycleCoeffs:
    """Linear map from (r0, r0', Delta) to the state at the next mid single support (2.53-2.55 at t = Ts + Td)."""
    _check_periods(t_single_s, t_double_s)
    w = omega_rad_s(h_m, g_m_s2)
    te = t_single_s + t_double_s
    a1, a2 = w * (t_single_s / 2.0 + t_double_s), w * t_single_s / 2.0
    g_r = (-np.sinh(a1) + np.sinh(a2)) / w + t_double_s
    g_v = -np.cosh(a1) + np.cosh(a2)
    return VspCycleCoeffs(crr=float(np.cosh(w * te)), crv=float(np.sinh(w * te) / w), br=float(g_r / t_double_s),
                          cvr=float(w * np.sinh(w * te)), cvv=float(np.cosh(w * te)), bv=float(g_v / t_double_s),
                          omega_rad_s=w, t_cycle_s=te)


def vsp_cycle_state(r0_m: ArrayLike, v0_m_s: ArrayLike, delta_m: ArrayLike, t_single_s: float,
                    t_double_s: float, h_m: float, t_s: ArrayLike,
                    g_m_s2: float = G_M_S2) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """COG (r, r', r'') and VSP u relative to the current VSP at t after mid single support (2.53-2.55).

    ``delta_m`` is the next VSP minus the current one.  Arrays broadcast; t may run past the
    cycle (the VSP then stays at Delta)."""
    _check_periods(t_single_s, t_double_s)
    w = omega_rad_s(h_m, g_m_s2)
    r0, v0 = np.asarray(r0_m, dtype=float), np.asarray(v0_m_s, dtype=float)
    ud = np.asarray(delta_m, dtype=float) / t_double_s
    t = np.asarray(t_s, dtype=float)
    t1, t2 = t_single_s / 2.0, t_single_s / 2.0 + t_double_s
    r = r0 * np.cosh(w * t) + v0 / w * np.sinh(w * t)
    v = r0 * w * np.sinh(w * t) + v0 * np.cosh(w * t)
    tau1 = np.clip(t - t1, 0.0, None)  # time into double support (0 before it)
    tau2 = np.clip(t - t2, 0.0, None)  # time after double support
    # a ramp u'(t - t1) switched on at t1 and off at t2, each switch with its homogeneous response
    r = r + ud * (tau1 - np.sinh(w * tau1) / w) - ud * (tau2 - np.sinh(w * tau2) / w)
    v = v + ud * (1.0 - np.cosh(w * tau1)) * (t > t1) - ud * (1.0 - np.cosh(w * tau2)) * (t > t2)
    u = ud * (np.clip(t, t1, t2) - t1)
    a = w * w * (r - u)
    return r, v, a, u


def vsp_delta_for_velocity(r0_m: ArrayLike, v0_m_s: ArrayLike, v_target_m_s: ArrayLike,
                           coeffs: VspCycleCoeffs) -> np.ndarray:
    """Next-VSP displacement Delta giving velocity v_target at the next mid single support
    (the (2.15) of the VSP planner, solved from 2.55)."""
    r0, v0 = np.asarray(r0_m, dtype=float), np.asarray(v0_m_s, dtype=float)
    return (np.asarray(v_target_m_s, dtype=float) - coeffs.cvr * r0 - coeffs.cvv * v0) / coeffs.bv


def vsp_delta_convergent(r0_m: ArrayLike, v0_m_s: ArrayLike, x_vsp_m: ArrayLike, x_cmd_m: ArrayLike,
                         v_cmd_m_s: ArrayLike, k_tr_1_s: float, coeffs: VspCycleCoeffs) -> np.ndarray:
    """Delta such that the velocity at the next mid single support satisfies (2.30),
    v_n = k_tr (x_cmd - x_n) + v_cmd, with x_n the COG position that Delta itself produces
    (the implicit form: x_n depends on Delta through 2.55).  ``x_vsp_m`` is the current
    VSP's absolute position, ``x_cmd_m``/``v_cmd_m_s`` the desired COG at that instant."""
    require_finite("k_tr_1_s", k_tr_1_s)
    if k_tr_1_s < 0.0:
        raise InvalidParameter(f"convergence gain k_tr must be >= 0 1/s, got {k_tr_1_s}")
    r0, v0 = np.asarray(r0_m, dtype=float), np.asarray(v0_m_s, dtype=float)
    a_r = coeffs.crr * r0 + coeffs.crv * v0 + np.asarray(x_vsp_m, dtype=float)
    a_v = coeffs.cvr * r0 + coeffs.cvv * v0
    return (k_tr_1_s * (np.asarray(x_cmd_m, dtype=float) - a_r) + np.asarray(v_cmd_m_s, dtype=float) - a_v) / (
        coeffs.bv + k_tr_1_s * coeffs.br)


def steady_sagittal_mid_velocity_m_s(stride_m: float, coeffs: VspCycleCoeffs) -> float:
    """Velocity at mid single support (COG over the VSP, r0 = 0) of the periodic gait with the
    given stride (one stepping point to the next); from r_e = stride in (2.55)."""
    return float(stride_m * (1.0 - coeffs.br) / coeffs.crv)


def steady_lateral_apex_m(delta_m: float, coeffs: VspCycleCoeffs) -> float:
    """Apex offset r0 (with r0' = 0) of the periodic lateral sway whose next VSP is Delta
    away; from r_e' = 0 in (2.55).  The sway is mirrored: r_e - Delta = -r0."""
    return float(-coeffs.bv * delta_m / coeffs.cvr)
