/* lpf.h: first-order low-pass filter for a fluctuant measurement time (prefix lpf_).
 *
 * Thesis 5.7.2, eq. 5.40 / 5.41: with a constant input u over m steps of T,
 *   y = (1 - exp(-G m T)) (u - y0) + y0
 * the exact (analytical) response, equal to the impulse-invariant discretisation
 * for m = 1 and valid for any m (S, T and M/T methods update at fluctuant times).
 * exp(-G m T) is never evaluated in the fast tick: lpf_configure tabulates
 * e(j 16^k) = exp(-G j 16^k T) for j = 0..15, k = 0..3, and lpf_alpha multiplies
 * the four hexadecimal digits of m (exact up to float rounding for m < 65536;
 * larger m is clamped). T is the caller's step (the observer uses half samples).
 */
#ifndef AD_LPF_H
#define AD_LPF_H

#include <stdint.h>

#define LPF_MAX_STEPS 65535u

typedef struct {
    float decay[4][16]; /* exp(-G T j 16^k) */
} lpf_table_t;

/* cutoff_rad_s >= 0, step_s = T > 0. */
void lpf_configure(lpf_table_t *t, float cutoff_rad_s, float step_s);

/* 1 - exp(-G m T), m >= 1 steps. */
static inline float lpf_alpha(const lpf_table_t *t, uint32_t m)
{
    if (m > LPF_MAX_STEPS) {
        m = LPF_MAX_STEPS;
    }
    return 1.0f - (t->decay[0][m & 15u] * t->decay[1][(m >> 4) & 15u]) *
                      (t->decay[2][(m >> 8) & 15u] * t->decay[3][(m >> 12) & 15u]);
}

#endif
