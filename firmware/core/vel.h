/* vel.h: velocity estimators from encoder counts (prefix vel_), thesis 5.5-5.8.
 *
 * Input each sample i (period T_s): m_e(i), the counts moved during the sample.
 * P = counts_per_rev (the counts the estimator sees: x4 edges on the drive),
 * unit velocity w_u = 2 pi / (P T_s) (one count per sample, 5.6.2).
 *
 * M method, eq. 5.24 / 5.28:  w(i) = w_u * sum_{j=0}^{n-1} m_e(i-j) / n
 *   Q_V = w_u / n (5.29), T_m = n T_s (5.31). Eq. 5.28 writes the sum from j = 0
 *   to n (n + 1 terms over n); read as the n most recent samples, the only
 *   reading for which 5.29 and 5.31 hold. Updated every sample.
 * T method, eq. 5.32: at each sample with a count (m_e != 0),
 *   w = w_u * (counts since the previous such sample) / m_s, m_s samples apart;
 *   Q_V = w_u / (m_s (m_s - 1)) (5.33), T_m = m_s T_s (5.35). Held in between.
 *   Above unit velocity every sample counts and it becomes the M method at n = 1.
 * M/T method (5.5.3, Ohmae): the window opens at a count and closes at the first
 *   sample with a count once at least n samples have passed; w = w_u * sum / m.
 *   Without a sub-sample timer the sample clock is its time base.
 * S method, eq. 5.36-5.39: w(i) = w_u * sum_{j=0}^{m_s-1} m_e(i-j) / m_s, computed
 *   only at a pulse alteration, m_s = samples since the previous alteration.
 *
 * Reading of the S method's ambiguities (aim: T-method accuracy in all ranges):
 *  - What is an alteration. Between k and k+1 unit velocities m_e takes the two
 *    values k and k+1; the thesis reads the pattern as "occasional pulses with an
 *    offset" (Fig. 5-11, 5-12). The offset is the BASE b: the value that repeats
 *    (two equal consecutive samples make it the base). An alteration is a sample
 *    with m_e != b, its sign is sign(m_e - b). The minority value is isolated at
 *    any constant speed, so alterations are the "occasional pulses" of a T method
 *    running on the fractional velocity, and the window between two of them
 *    holds exactly k*m_s +- 1 counts between two edge crossings of the same kind:
 *    the T method's resolution 5.37 at every speed. Reading every change of m_e
 *    as an alteration would make a low-speed train 0,0,1,0,0,1 alternate in sign
 *    (0->1, 1->0) and defeat both 5.36 and 5.7.1; this reading keeps the thesis's
 *    note that "regular alterations are always the same sign except the moment
 *    the velocity overstrides the multiple of unit velocity". When the base
 *    changes (crossing a half-integer unit velocity) the sign memory is cleared,
 *    so the first alteration of the new base is not taken for a disordered one.
 *  - What the cancellation outputs (5.7.1). An alteration of opposite sign to
 *    the previous one cancels it: the pair is undone as if neither had
 *    happened: the estimate, its window and its age return to what they were
 *    before the first of the pair, and the two windows merge, so the next
 *    regular alteration averages over the whole interval since the last genuine
 *    edge. The thesis prints w_u * m_e(i-1) ("multiple of unit velocity"); taken
 *    literally m_e(i-1) is the disordered sample itself (e.g. 2 at 1 unit), so it
 *    is read as the base multiple; undoing is equal to it at a multiple of unit
 *    velocity and at standstill (the restored estimate is the base multiple) and
 *    better in between, where the restored T estimate keeps its resolution
 *    instead of collapsing to the multiple. Only one level is undone: a genuine
 *    reversal costs one absorbed pair (the count really returned) and the next
 *    alteration of the new sign is regular.
 *  - Compulsory measurement (5.8.3, Fig. 5-22): when the estimate is n_c samples
 *    old (n_c = n_opt, eq. 5.49: n_opt = floor(sqrt(2 pi / (P T_s^2 A_max)) + 1);
 *    eq. 5.45 prints T_s instead of T_s^2 and +1 under the root, 5.49 is the
 *    dimensionally right form and gives the stated 237), the estimate becomes
 *    the M-method average over the last n_c samples, "the accuracy of M method at
 *    n = n_opt". The alteration window is NOT restarted by it (a T method measures
 *    the whole pulse interval; restarting would put the next window's start at
 *    an arbitrary phase). The same rule applies to the T and M/T methods.
 *  - vel_window_samples (params.toml) is n of the M and M/T methods; the S and T
 *    methods use n_c from max_acc_rad_s2 (or n_opt_samples when A_max <= 0).
 *  - n_c and the M window are bounded by VEL_RING_LEN samples (int16 ring).
 * Information age reported with each estimate: window/2 + samples held (5.8.1).
 */
#ifndef AD_VEL_H
#define AD_VEL_H

#include <stdbool.h>
#include <stdint.h>

#ifndef VEL_RING_LEN
#define VEL_RING_LEN 1024u /* longest M window / compulsory interval, samples (2 B each) */
#endif

typedef enum {
    VEL_METHOD_M = 0,
    VEL_METHOD_T = 1,
    VEL_METHOD_MT = 2,
    VEL_METHOD_S = 3,
} vel_method_t;

typedef struct {
    vel_method_t method;
    uint32_t counts_per_rev;   /* P, >= 1 */
    float dt_s;                /* T_s, sample period, > 0 */
    uint32_t window_samples;   /* n for M and M/T, 1..VEL_RING_LEN */
    float max_acc_rad_s2;      /* A_max for n_opt; <= 0 uses n_opt_samples */
    uint32_t n_opt_samples;    /* used when max_acc_rad_s2 <= 0, >= 1 */
    bool cancel_alternate;     /* S method: 5.7.1 cancellation on (default) */
    /* derived by vel_configure */
    float unit_vel_rad_s;      /* w_u = 2 pi / (P T_s) */
    uint32_t n_opt;            /* eq. 5.49 (unclamped) */
    uint32_t ring_n;           /* ring window: n (M), n_c (T, S), max(n, n_c) (M/T) */
    float ring_scale;          /* w_u / ring_n */
} vel_config_t;

typedef struct {
    int16_t ring[VEL_RING_LEN]; /* m_e of the last ring_n samples */
    uint32_t ring_head;
    int32_t ring_sum;           /* sum of the ring window */
    uint32_t n;                 /* samples since reset (wraps) */
    int32_t prev_me;            /* m_e(i-1) */
    int32_t base;               /* S: offset multiple of unit velocity */
    int32_t sync_sum;           /* counts since the last alteration (T, M/T, S) */
    uint32_t sync_len;          /* samples since the last alteration */
    int8_t last_sign;           /* S: sign of the last alteration, 0 unknown */
    bool undo_valid;            /* S: the last alteration can be cancelled */
    int8_t undo_last_sign;
    int32_t undo_sync_sum;
    uint32_t undo_sync_len;
    float undo_vel_rad_s;
    uint32_t undo_window;
    uint32_t undo_upd_at;
    float vel_rad_s;            /* current estimate */
    uint32_t window;            /* samples averaged in the current estimate */
    uint32_t upd_at;            /* n at which the current estimate was made */
    uint32_t cancellations;     /* S: alternate pairs cancelled */
    uint32_t compulsory;        /* compulsory measurements made */
} vel_state_t;

/* Derive coefficients; returns 0, or -1 for a bad configuration (left unusable). */
int vel_configure(vel_config_t *cfg);
/* n_opt of eq. 5.49 (>= 1). */
uint32_t vel_n_opt(uint32_t counts_per_rev, float dt_s, float max_acc_rad_s2);
void vel_reset(vel_state_t *st);
/* Fast tick: counts moved in this sample; returns true when the estimate changed
 * (new measurement, cancellation or compulsory measurement). */
bool vel_update(const vel_config_t *cfg, vel_state_t *st, int32_t me_counts);
/* Age of the information in the estimate, samples: window/2 + samples held. */
float vel_age_samples(const vel_state_t *st);

#endif
