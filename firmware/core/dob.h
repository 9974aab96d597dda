/* dob.h: disturbance observer, reaction torque observer and acceleration control
 * (prefix dob_), thesis 5.3-5.4 and 5.7.2. All quantities motor side.
 *
 * Disturbance (eq. 5.3, 5.4):  tau_dis = tau_l + dJ theta'' - dK_t I = K_tn I - J_n s w
 * Observer (eq. 5.5 / 5.6, Fig. 5-2, read with the velocity filter on BOTH paths):
 *     tau_dis_hat = G_dis/(s+G_dis) G_v/(s+G_v) (K_tn I - J_n s w)
 *   Reading. Printed literally, eq. 5.5 filters only the velocity path by G_v:
 *   tau^ = Q_dis (K I - Q_v J s w). For the nominal plant (K I - J s w = tau_l)
 *   that is Q_dis tau_l + Q_dis (1 - Q_v) J s w: the plant's own acceleration
 *   leaks into the estimate through s/(s+G_v), and acceleration control closed
 *   on it gives a/a_ref = (s+G_d)(s+G_v) / ((s+G_d)(s+G_v) - G_d s), 26 % off at
 *   20 Hz with both cutoffs at 500 rad/s, 91 % at 100 rad/s. The observer's
 *   purpose (5.3.2: "the control system with disturbance observer is an
 *   acceleration control system in essence") needs tau^ = Q tau_dis, i.e. one
 *   filter Q applied to both the input and the output information, as in the
 *   standard form G/(s+G) (K I + J G w) - J G w (no differentiator). G_v is read
 *   as a second low-pass stage of that common Q (Fig. 5-3, the equivalent form,
 *   where the velocity filter sits before the difference): Q = Q_dis Q_v; with
 *   G_v >> G_dis it is the standard first-order observer. Then a = a_ref -
 *   (1 - Q) tau_dis / J_n: ideal tracking of a_ref at every frequency for the
 *   nominal plant, rejection of tau_dis below the cutoffs (test_dob.c checks
 *   the 20 Hz tracking and the absence of leak).
 * Discrete form for a fluctuant measurement time (Fig. 5-19, eq. 5.41). The
 * observer runs when a velocity measurement arrives (every tick for the M
 * method, at alterations / compulsory measurements for S, T, M/T). A measurement
 * w_k averages the velocity over its window of m_k samples, so it describes the
 * window's centre c_k = n_k - m_k/2, not the present. Fig. 5-19 gives the
 * observer the current "synchronous to the pulse alteration"; read here as: the
 * current averaged over the same span as the velocity change, (c_{k-1}, c_k]
 * (the drive keeps a short history of the current for that; centres are kept in
 * half samples, a half-sample current being the mean of its two neighbours).
 * Over the span the mean acceleration is (w_k - w_{k-1}) / (d T_s), so the raw
 * disturbance (5.4) is held at
 *     u    = K_tn mean(I over (c_{k-1}, c_k]) - J_n (w_k - w_{k-1}) / (d T_s)
 * and the two filters respond exactly to it (e_x = exp(-G_x d T_s), eq. 5.41):
 *     z+   = u + (z - u) e_v                                 z = Q_v u
 *     tau^+ = u + (tau^ - u) e_d + (z - u) G_d/(G_d - G_v) (e_v - e_d)
 *   (when |G_d - G_v| < 1 % of G_d the last factor is its limit G d T_s e_d).
 *   Pairing input and output over one span matters: with the
 *   present current against a velocity m/2 samples old, every current change
 *   would read as a disturbance for m/2 samples and close a delayed positive
 *   loop through tau^ (the observer goes unstable once G_dis times the delay
 *   nears pi/2, e.g. at G_dis = 500 rad/s with a 3 ms S-method window); paired,
 *   u equals the true disturbance whatever the current does (nominal plant),
 *   and only the model error closes a loop. Spans that would run backwards
 *   (a cancellation restoring a longer window) are skipped.
 *   Current history: DOB_HIST_LEN samples, 1e-4 A resolution; a centre more
 *   than DOB_HIST_LEN/2 samples back is clamped there (the previous centre to
 *   the oldest sample), which only matters for windows over DOB_HIST_LEN - 2
 *   samples (1022 by default, 510 in the STM32G4 images, where VEL_RING_LEN = 256
 *   bounds every M window, n_c and S minimum window the drive accepts; longer S
 *   windows at very low speed are paired over the clamped span).
 * Multirate (5.4, eq. 5.19-5.23): the output (encoder, observer, desired current
 *   I_m) runs every fast tick T_y; the current actually applied I^real is renewed
 *   every cur_update_divider ticks (T_u = n T_y, eq. 5.7) and held (5.19). The
 *   proposed observer (5.23) is fed the desired I_m; the conventional one (5.21)
 *   the held I^real; dob_config_t.use_desired_input selects (default proposed).
 * Reaction torque observer: tau_reac^ = G_r/(s+G_r) (z - f(w)) (z: the span mean) with the modelled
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
    lpf_table_t lpf_v, lpf_dis, lpf_reac; /* steps of T_y / 2 */
    float inv_half_dt;          /* 2 / T_y */
    float j_over_kt;            /* J_n / K_tn, A per rad/s^2 */
    float inv_kt;               /* 1 / K_tn, A per N.m */
    float inv_gv;               /* 1 / G_v */
    bool equal_cutoffs;         /* |G_dis - G_v| < 1 % of G_dis: the double-pole limit */
    float cross_coef;           /* G_dis / (G_dis - G_v) */
    float g_dis_half_dt;        /* G_dis T_y / 2 */
} dob_config_t;

#ifndef DOB_HIST_LEN
#define DOB_HIST_LEN 1024u /* current history, samples (4 B each); power of two, >= VEL_RING_LEN
                             (a build size parameter: the STM32G4 images set 512) */
#endif
#define DOB_CUR_Q_PER_A 10000.0f /* history resolution 1e-4 A */

typedef struct {
    bool primed;          /* first measurement seen (w_f starts at it: no start-up kick) */
    uint32_t n;           /* samples since reset */
    uint32_t c2_prev;     /* centre of the previous measurement, half samples (2 n - m) */
    uint32_t cur_cum;     /* running sum of the current, 1e-4 A units, wrapping */
    float vel_prev_rad_s; /* the previous measurement w_{k-1} */
    float z_Nm;           /* G_v/(s+G_v) (K_tn I - J_n s w) */
    float acc_rad_s2;     /* mean acceleration over the last span, (w_k - w_{k-1}) / span */
    float tau_dis_Nm;     /* tau_dis^ */
    float tau_reac_Nm;    /* tau_reac^ */
    uint32_t hist[DOB_HIST_LEN]; /* cur_cum after sample i at [i % DOB_HIST_LEN]; last, so the
                                    fields above are within one load's offset range */
} dob_state_t;

int dob_configure(dob_config_t *cfg);
void dob_reset(dob_state_t *st);
/* Fast tick: the current the observer is fed for the sample that just ended
 * (|cur_A| < 20 kA). */
static inline void dob_input(dob_state_t *st, float cur_A)
{
    st->cur_cum += (uint32_t)(int32_t)(cur_A * DOB_CUR_Q_PER_A);
    st->n++;
    st->hist[st->n & (DOB_HIST_LEN - 1u)] = st->cur_cum;
}
/* On a velocity measurement (vel_update returned true): the estimate and the
 * number of samples it averages (vel_state_t.window). */
void dob_update(const dob_config_t *cfg, dob_state_t *st, float vel_rad_s, uint32_t window_samples);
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
