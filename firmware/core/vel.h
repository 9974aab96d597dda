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
 *   only at a pulse alteration, m_s = samples since the previous alteration
 *   (s_min_window = 1); in general m_s = samples since the newest earlier
 *   alteration at least s_min_window samples back (a whole number L of
 *   alteration intervals, Q_V = w_u L / (m_s (m_s - 1)), 5.37 for L = 1).
 *   Eq. 5.36 sums j = 0..m_s (m_s + 1 terms over m_s), read as 5.28 is.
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
 *    before the first of the pair, and the two windows merge (the first
 *    alteration leaves the list of window starts, see below), so the next
 *    regular alteration averages over the whole interval since the last genuine
 *    edge. The thesis prints w_u * m_e(i-1) ("multiple of unit velocity"); taken
 *    literally m_e(i-1) is the disordered sample itself (e.g. 2 at 1 unit), so it
 *    is read as the base multiple; undoing is equal to it at a multiple of unit
 *    velocity and at standstill (the restored estimate is the base multiple) and
 *    better in between, where the restored T estimate keeps its resolution
 *    instead of collapsing to the multiple. Only one level is undone: a genuine
 *    reversal costs one absorbed pair (the count really returned) and the next
 *    alteration of the new sign is regular. The pair is also taken out of the
 *    ring window (each sample's m_e becomes the base), so the compulsory
 *    measurement below never sees half of a cancelled pair (which would be the
 *    M method's +-w_u/n_c spike at standstill).
 *  - Compulsory measurement (5.8.3, Fig. 5-22): when the estimate is n_c samples
 *    old (n_c = n_opt, eq. 5.49: n_opt = floor(sqrt(2 pi / (P T_s^2 A_max)) + 1);
 *    eq. 5.45 prints T_s instead of T_s^2 and +1 under the root, 5.49 is the
 *    dimensionally right form and gives the stated 237), the estimate becomes
 *    the M-method average over the last n_c samples, "the accuracy of M method at
 *    n = n_opt". The alteration window is NOT restarted by it (a T method measures
 *    the whole pulse interval; restarting would put the next window's start at
 *    an arbitrary phase). The same rule applies to the T and M/T methods.
 *  - Window length (s_min_window, vel_s_min_window_samples; 1 = the pure 5.36).
 *    Every regular alteration closes a window, and the window reaches back to
 *    the newest stored alteration at least s_min_window samples old (the last
 *    VEL_ALT_LEN - 1 = 63 alterations are kept, with the count at each), so it
 *    spans L >= 1 whole alteration intervals and is updated at every
 *    alteration. Both ends are alterations, where the count phase lies within f
 *    of an edge (f: the speed's distance to the base multiple, in units), so
 *    each measurement is within w_u f / W of the window's mean speed, W its
 *    length; since W f < L + f, that is at most w_u L / (W (W - 1)), which is
 *    5.37 for L = 1 (generalised: the T method's resolution over L pulses).
 *    This is the M/T method's minimum time T_c (5.6.2: M/T beats T between 3.14
 *    and 12.57 rad/s for that reason) applied to the S method, but sliding: it
 *    costs no hold time (the window closes at every alteration, not once per
 *    T_c), only W/2 of age.
 *  - Bias of the held output (why s_min_window matters). Each window's value is
 *    held over the NEXT alteration interval, and at a constant speed the next
 *    interval's length is anti-correlated with the window's error (the count
 *    phase at the closing alteration sets both): at 2.6 w_u pure windows of 2
 *    and 3 samples read 2.5 and 2.667 w_u and are held 3 and 2 samples, a
 *    time average of 2.567 w_u (-1.05 rad/s at 2000 counts/rev, 10 kHz) although
 *    every measurement is within 5.37; the T method has the same property.
 *    The time average is a weighted mean of measurements, so its error is
 *    within w_u f / W_min (test_vel.c: test_s_mean_error); with windows of
 *    several intervals the correlation shrinks (the window's error is spread
 *    over W samples while the hold varies by one sample): over 80 constant
 *    speeds 0.05..5 w_u the mean |error| of the held output is 0.164 rad/s pure
 *    and 0.009 rad/s with s_min_window = 32, the drive's default (closed-loop
 *    velocity offset at 40 rad/s: -0.22 and -0.001 rad/s, make
 *    bench-firmware-closed-loop). Near a multiple of w_u (interval > n_c) the
 *    compulsory M measurement holds the output and the bound is w_u f < w_u/n_c.
 *  - vel_window_samples (params.toml) is n of the M and M/T methods; the S and T
 *    methods use n_c from max_acc_rad_s2 (or n_opt_samples when A_max <= 0) and
 *    the S method s_min_window (vel_s_min_window_samples).
 *  - n_c and the M window are bounded by VEL_RING_LEN samples (int16 ring).
 *    VEL_RING_LEN is a size parameter of the build (default 1024, enough for
 *    Table 5.4's n = 1000; the STM32G4 images set 256 to fit 8 KiB of RAM). The
 *    drive refuses vel_window_samples and vel_s_min_window_samples above it with
 *    OutOfRange (drv.c), so a build answers its real capacity; n_c above it is
 *    clamped to it.
 * Information age reported with each estimate: window/2 + samples held (5.8.1).
 */
#ifndef AD_VEL_H
#define AD_VEL_H

#include <stdbool.h>
#include <stdint.h>

#ifndef VEL_RING_LEN
#define VEL_RING_LEN 1024u /* longest M window / compulsory interval / S min window, samples (2 B each) */
#endif

#ifndef VEL_ALT_LEN
#define VEL_ALT_LEN 64u /* S method: latest alterations kept (window starts); power of two */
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
    uint32_t s_min_window;     /* S method: shortest measurement window, samples (1 = pure 5.36);
                                  the window spans at most VEL_ALT_LEN - 1 alteration intervals */
    /* derived by vel_configure */
    float unit_vel_rad_s;      /* w_u = 2 pi / (P T_s) */
    uint32_t n_opt;            /* eq. 5.49 (unclamped) */
    uint32_t ring_n;           /* ring window: n (M), n_c (T, S), max(n, n_c) (M/T) */
    float ring_scale;          /* w_u / ring_n */
} vel_config_t;

typedef struct {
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
    float undo_vel_rad_s;
    uint32_t undo_window;
    uint32_t undo_upd_at;
    uint32_t cum;               /* S: counts since reset (wrapping) */
    uint32_t alt_head;          /* S: slot of the newest */
    uint32_t alt_tail;          /* S: slot of the current window start */
    uint32_t alt_len;           /* S: alterations stored (1..VEL_ALT_LEN) */
    uint32_t undo_n;            /* sample number of the alteration that may be cancelled */
    uint32_t undo_ring_pos;     /* its ring slot */
    int32_t undo_dev;           /* its deviation m_e - base */
    float vel_rad_s;            /* current estimate */
    uint32_t window;            /* samples averaged in the current estimate */
    uint32_t upd_at;            /* n at which the current estimate was made */
    uint32_t cancellations;     /* S: alternate pairs cancelled */
    uint32_t compulsory;        /* compulsory measurements made */
    /* the arrays last, so the fields above are within one load's offset range */
    uint32_t alt_n[VEL_ALT_LEN];/* S: sample number of the latest alterations (ring) */
    uint32_t alt_c[VEL_ALT_LEN];/* S: cum at each of them */
    int16_t ring[VEL_RING_LEN]; /* m_e of the last ring_n samples */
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
