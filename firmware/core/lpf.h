/* lpf.h: first-order low-pass filter for a fluctuant measurement time (prefix lpf_).
 *
 * Thesis 5.7.2, eq. 5.40 / 5.41: with a constant input u over m samples of T_s,
 *   y = (1 - exp(-G m T_s)) (u - y0) + y0
 * the exact (analytical) response, equal to the impulse-invariant discretisation
 * for m = 1 and valid for any m (S, T and M/T methods update at fluctuant times).
 * exp(-G m T_s) is never evaluated in the fast tick: lpf_configure tabulates
 * e(j 16^k) = exp(-G j 16^k T_s) for j = 0..15, k = 0..2, and lpf_alpha multiplies
 * the three digits of m (exact up to float rounding, m < 4096; larger m is
 * clamped, where the decay is below exp(-4096 G T_s)).
 */
#ifndef AD_LPF_H
#define AD_LPF_H

#include <stdint.h>

#define LPF_MAX_SAMPLES 4095u

typedef struct {
    float decay[3][16]; /* exp(-G T_s j 16^k) */
} lpf_table_t;

/* cutoff_rad_s >= 0, dt_s > 0. */
void lpf_configure(lpf_table_t *t, float cutoff_rad_s, float dt_s);

/* 1 - exp(-G m T_s), m >= 1 samples. */
static inline float lpf_alpha(const lpf_table_t *t, uint32_t m)
{
    if (m > LPF_MAX_SAMPLES) {
        m = LPF_MAX_SAMPLES;
    }
    return 1.0f - t->decay[0][m & 15u] * t->decay[1][(m >> 4) & 15u] * t->decay[2][(m >> 8) & 15u];
}

#endif
