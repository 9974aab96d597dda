/* dob.h: disturbance observer, reaction torque observer and acceleration control
 * (prefix dob_), thesis 5.3-5.4 and 5.7.2. All quantities motor side.
 *
 * Disturbance (eq. 5.3, 5.4):  tau_dis = tau_l + dJ theta'' - dK_t I = K_tn I - J_n s w
 * Observer (eq. 5.5 / 5.6, Fig. 5-2): tau_dis_hat = G_dis/(s+G_dis) (K_tn I - J_n s G_v/(s+G_v) w)
 *   implemented as the equivalent form of Fig. 5-3 without a differentiator:
 *     w_f  = G_v/(s+G_v) w                    (velocity LPF)
 *     a^   = s w_f = G_v (w - w_f)            (filtered acceleration)
 *     tau^ = G_dis/(s+G_dis) (K_tn I - J_n a^)
 * Discrete form for a fluctuant measurement time (Fig. 5-19, eq. 5.41): the
 * observer runs when a velocity measurement arrives, m samples after the previous
 * one (m = 1 for the M method, m_s or the compulsory interval for S/T/M-T); w is
 * held over those m samples and the current is its mean over them (the input
 * "given synchronous to the pulse alteration"):
 *     w_f+ = w_f + alpha_v(m) (w - w_f)             alpha(m) = 1 - exp(-G m T_s)
 *     a^   = (w_f+ - w_f) / (m T_s)                  mean of s w_f over the interval
 *     u    = K_tn mean(I) - J_n a^
 *     tau^+ = tau^ + alpha_dis(m) (u - tau^)
 *   Each step is the exact response of the continuous filter to inputs held over
 *   the interval, so the observer's bandwidth does not depend on when the
 *   measurements arrive.
 * Multirate (5.4, eq. 5.19-5.23): the output (encoder, observer, desired current
 *   I_m) runs every fast tick T_y; the current actually applied I^real is renewed
 *   every cur_update_divider ticks (T_u = n T_y, eq. 5.7) and held (5.19). The
 *   proposed observer (5.23) is fed the desired I_m; the conventional one (5.21)
 *   the held I^real; dob_config_t.use_desired_input selects (default proposed).
 * Reaction torque observer: tau_reac^ = G_r/(s+G_r) (u - f(w)) with the modelled
 *   friction f(w) = F_c sign(w) + F_v w; the disturbance estimate less the known
 *   terms, i.e. the external torque (the thesis's EFOB of 5.9.2).
 * Acceleration control (5.3.2): I_ref = (J_n/K_tn) a_ref + tau^/K_tn, clamped at
 *   +-current_limit_A; a_ref is motor side (the drive multiplies the joint-side
 *   reference by gear_ratio before calling).
 */
#ifndef AD_DOB_H
#define AD_DOB_H

#include <stdbool.h>
#include <stdint.h>

#include "lpf.h"

typedef struct {
    float j_n_kgm2;             /* nominal inertia J_n at the motor shaft, > 0 */
    float kt_n_Nm_A;            /* nominal torque constant K_tn, > 0 */
    float g_v_rad_s;            /* velocity LPF cutoff G_v, > 0 */
    float g_dis_rad_s;          /* observer cutoff G_dis, > 0 */
    float g_reac_rad_s;         /* reaction observer cutoff, > 0 */
    float dt_s;                 /* fast tick T_y, > 0 */
    float fric_coulomb_Nm;      /* modelled Coulomb friction, >= 0 */
    float fric_viscous_Nm_s_rad;/* modelled viscous friction, >= 0 */
    float cur_limit_A;          /* current clamp, >= 0 */
    bool use_desired_input;     /* true: eq. 5.23 (desired I_m), false: eq. 5.21 (held I^real) */
    /* derived by dob_configure */
    lpf_table_t lpf_v, lpf_dis, lpf_reac;
    float inv_dt;               /* 1 / T_y */
    float j_over_kt;            /* J_n / K_tn, A per rad/s^2 */
    float inv_kt;               /* 1 / K_tn, A per N.m */
} dob_config_t;

typedef struct {
    bool primed;          /* first measurement seen (w_f starts at it: no start-up kick) */
    float vel_f_rad_s;    /* w_f */
    float acc_rad_s2;     /* a^, last interval */
    float tau_dis_Nm;     /* tau_dis^ */
    float tau_reac_Nm;    /* tau_reac^ */
    float cur_sum_A;      /* sum of the observer's input current since the last update */
    uint32_t cur_n;       /* samples in cur_sum_A */
} dob_state_t;

int dob_configure(dob_config_t *cfg);
void dob_reset(dob_state_t *st);
/* Fast tick: the current the observer is fed for the sample that just ended. */
static inline void dob_input(dob_state_t *st, float cur_A)
{
    st->cur_sum_A += cur_A;
    st->cur_n++;
}
/* On a velocity measurement (vel_update returned true). */
void dob_update(const dob_config_t *cfg, dob_state_t *st, float vel_rad_s);
/* Acceleration control: current reference for a motor-side a_ref; *clamped is
 * set when the clamp acted. */
static inline float dob_cur_ref_A(const dob_config_t *cfg, const dob_state_t *st, float acc_ref_rad_s2,
                                  bool *clamped)
{
    float i = cfg->j_over_kt * acc_ref_rad_s2 + st->tau_dis_Nm * cfg->inv_kt;
    float lim = cfg->cur_limit_A;
    *clamped = false;
    if (i > lim) {
        i = lim;
        *clamped = true;
    } else if (i < -lim) {
        i = -lim;
        *clamped = true;
    } else if (!(i == i)) { /* NaN never reaches the power stage */
        i = 0.0f;
        *clamped = true;
    }
    return i;
}

#endif
