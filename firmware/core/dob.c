/* dob.c: disturbance / reaction torque observers; equations in dob.h. */
#include "dob.h"

_Static_assert((DOB_HIST_LEN & (DOB_HIST_LEN - 1u)) == 0u && DOB_HIST_LEN >= 4u && DOB_HIST_LEN <= 2048u,
               "DOB_HIST_LEN must be a power of two, at most 2048 (dob_update uses three hex digits of the span)");

int dob_configure(dob_config_t *cfg)
{
    if (!(cfg->j_n_kgm2 > 0.0f) || !(cfg->kt_n_Nm_A > 0.0f) || !(cfg->g_v_rad_s > 0.0f) ||
        !(cfg->g_dis_rad_s > 0.0f) || !(cfg->g_reac_rad_s > 0.0f) || !(cfg->dt_s > 0.0f) ||
        !(cfg->cur_limit_A >= 0.0f) || !(cfg->fric_coulomb_Nm >= 0.0f) || !(cfg->fric_viscous_Nm_s_rad >= 0.0f)) {
        return -1;
    }
    float half = 0.5f * cfg->dt_s;
    lpf_configure(&cfg->lpf_v, cfg->g_v_rad_s, half);
    lpf_configure(&cfg->lpf_dis, cfg->g_dis_rad_s, half);
    lpf_configure(&cfg->lpf_reac, cfg->g_reac_rad_s, half);
    cfg->inv_half_dt = 1.0f / half;
    cfg->j_over_kt = cfg->j_n_kgm2 / cfg->kt_n_Nm_A;
    cfg->inv_kt = 1.0f / cfg->kt_n_Nm_A;
    cfg->inv_gv = 1.0f / cfg->g_v_rad_s;
    float dg = cfg->g_dis_rad_s - cfg->g_v_rad_s;
    cfg->equal_cutoffs = dg < 0.01f * cfg->g_dis_rad_s && -dg < 0.01f * cfg->g_dis_rad_s;
    cfg->cross_coef = cfg->equal_cutoffs ? 0.0f : cfg->g_dis_rad_s / dg;
    cfg->g_dis_half_dt = cfg->g_dis_rad_s * half;
    return 0;
}

void dob_reset(dob_state_t *st)
{
    st->primed = false;
    st->n = 0u;
    st->c2_prev = 0u;
    st->cur_cum = 0u;
    for (uint32_t k = 0u; k < DOB_HIST_LEN; k++) {
        st->hist[k] = 0u;
    }
    st->z_Nm = 0.0f;
    st->vel_prev_rad_s = 0.0f;
    st->acc_rad_s2 = 0.0f;
    st->tau_dis_Nm = 0.0f;
    st->tau_reac_Nm = 0.0f;
}

/* Twice the running current sum at half-sample index c2 (wrapping units). */
static uint32_t dob_cum2(const dob_state_t *st, uint32_t c2)
{
    uint32_t lo = c2 >> 1;
    uint32_t hi = (c2 + 1u) >> 1;
    return st->hist[lo & (DOB_HIST_LEN - 1u)] + st->hist[hi & (DOB_HIST_LEN - 1u)];
}

void dob_update(const dob_config_t *cfg, dob_state_t *st, float vel_rad_s, uint32_t window_samples)
{
    /* a centre at most half the history back, the previous one at most all of it,
     * so a clamped span never collapses */
    const uint32_t max_back2 = 2u * (DOB_HIST_LEN - 2u);
    const uint32_t max_centre2 = DOB_HIST_LEN - 2u;
    uint32_t back2 = window_samples > max_centre2 ? max_centre2 : window_samples; /* window/2 samples back */
    uint32_t c2 = 2u * st->n - back2;
    if (!st->primed) {
        st->primed = true;
        st->vel_prev_rad_s = vel_rad_s;
        st->c2_prev = c2;
        return;
    }
    uint32_t c2_prev = st->c2_prev;
    if ((uint32_t)(2u * st->n - c2_prev) > max_back2) {
        c2_prev = 2u * st->n - max_back2;
    }
    int32_t span2 = (int32_t)(c2 - c2_prev);
    if (span2 <= 0) {
        return; /* the measurement does not describe a later time */
    }
    st->c2_prev = c2;
    uint32_t m = (uint32_t)span2;
    float inv_span = 1.0f / (float)m;                /* per half sample */
    int32_t q2 = (int32_t)(dob_cum2(st, c2) - dob_cum2(st, c2_prev)); /* 2 x sum, 1e-4 A */
    float cur_A = (float)q2 * inv_span * (1.0f / DOB_CUR_Q_PER_A);
    float inv_span_s = inv_span * cfg->inv_half_dt;
    /* The measurements w_{k-1}, w_k describe the centres of their windows, so
     * over the span between them the mean acceleration is (w_k - w_{k-1}) / span
     * and the mean current cur_A: the raw disturbance (eq. 5.4) over the span is
     *   u = K_tn I - J_n (w_k - w_{k-1}) / span,
     * and tau^ = G_dis/(s+G_dis) G_v/(s+G_v) u (eq. 5.5 read with the velocity
     * filter on both paths, see dob.h). Exact response to u held over the span:
     *   z+   = u + (z - u) e_v                        z = G_v/(s+G_v) u
     *   tau+ = u + (tau - u) e_d + (z - u) G_d/(G_d - G_v) (e_v - e_d) */
    /* exp(-G m T/2) of the three filters from one split of m into hex digits
     * (the tables of lpf.h; m <= 2 (DOB_HIST_LEN - 2) < 4096, so the fourth
     * digit is 0, its factor 1, and no clamp is needed) */
    const uint32_t i0 = m & 15u, i1 = (m >> 4) & 15u, i2 = m >> 8;
    const lpf_table_t *tv = &cfg->lpf_v, *td = &cfg->lpf_dis, *tr = &cfg->lpf_reac;
    /* e = 1 - alpha as lpf_alpha rounds it (the results stay bit-identical) */
    float e_v = 1.0f - (1.0f - (tv->decay[0][i0] * tv->decay[1][i1]) * tv->decay[2][i2]);
    float e_d = 1.0f - (1.0f - (td->decay[0][i0] * td->decay[1][i1]) * td->decay[2][i2]);
    float e_r = (tr->decay[0][i0] * tr->decay[1][i1]) * tr->decay[2][i2];
    float acc = (vel_rad_s - st->vel_prev_rad_s) * inv_span_s;
    st->vel_prev_rad_s = vel_rad_s;
    float u_raw = cfg->kt_n_Nm_A * cur_A - cfg->j_n_kgm2 * acc;
    float dz = st->z_Nm - u_raw;
    float cross; /* G_d/(G_d - G_v) (e_v - e_d), or its limit G t e^{-G t} */
    if (cfg->equal_cutoffs) {
        cross = cfg->g_dis_half_dt * (float)m * e_d;
    } else {
        cross = cfg->cross_coef * (e_v - e_d);
    }
    float tau_new = u_raw + (st->tau_dis_Nm - u_raw) * e_d + dz * cross;
    st->z_Nm = u_raw + dz * e_v;
    st->acc_rad_s2 = acc;
    /* span mean of z, the reaction observer's input */
    float u = u_raw + dz * (1.0f - e_v) * inv_span_s * cfg->inv_gv;
    st->tau_dis_Nm = tau_new;
    float fric = cfg->fric_viscous_Nm_s_rad * vel_rad_s;
    if (vel_rad_s > 0.0f) {
        fric += cfg->fric_coulomb_Nm;
    } else if (vel_rad_s < 0.0f) {
        fric -= cfg->fric_coulomb_Nm;
    }
    st->tau_reac_Nm += (1.0f - e_r) * (u - fric - st->tau_reac_Nm);
}
