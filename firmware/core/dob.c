/* dob.c: disturbance / reaction torque observers; equations in dob.h. */
#include "dob.h"

int dob_configure(dob_config_t *cfg)
{
    if (!(cfg->j_n_kgm2 > 0.0f) || !(cfg->kt_n_Nm_A > 0.0f) || !(cfg->g_v_rad_s > 0.0f) ||
        !(cfg->g_dis_rad_s > 0.0f) || !(cfg->g_reac_rad_s > 0.0f) || !(cfg->dt_s > 0.0f) ||
        !(cfg->cur_limit_A >= 0.0f) || !(cfg->fric_coulomb_Nm >= 0.0f) || !(cfg->fric_viscous_Nm_s_rad >= 0.0f)) {
        return -1;
    }
    lpf_configure(&cfg->lpf_v, cfg->g_v_rad_s, cfg->dt_s);
    lpf_configure(&cfg->lpf_dis, cfg->g_dis_rad_s, cfg->dt_s);
    lpf_configure(&cfg->lpf_reac, cfg->g_reac_rad_s, cfg->dt_s);
    cfg->inv_dt = 1.0f / cfg->dt_s;
    cfg->j_over_kt = cfg->j_n_kgm2 / cfg->kt_n_Nm_A;
    cfg->inv_kt = 1.0f / cfg->kt_n_Nm_A;
    return 0;
}

void dob_reset(dob_state_t *st)
{
    st->primed = false;
    st->vel_f_rad_s = 0.0f;
    st->acc_rad_s2 = 0.0f;
    st->tau_dis_Nm = 0.0f;
    st->tau_reac_Nm = 0.0f;
    st->cur_sum_A = 0.0f;
    st->cur_n = 0u;
}

void dob_update(const dob_config_t *cfg, dob_state_t *st, float vel_rad_s)
{
    uint32_t m = st->cur_n;
    if (m == 0u) {
        return;
    }
    float inv_m = 1.0f / (float)m;
    float cur_A = st->cur_sum_A * inv_m;
    st->cur_sum_A = 0.0f;
    st->cur_n = 0u;
    if (!st->primed) {
        st->primed = true;
        st->vel_f_rad_s = vel_rad_s;
    }
    float vf = st->vel_f_rad_s;
    float vf_new = vf + lpf_alpha(&cfg->lpf_v, m) * (vel_rad_s - vf);
    float acc = (vf_new - vf) * cfg->inv_dt * inv_m;
    st->vel_f_rad_s = vf_new;
    st->acc_rad_s2 = acc;
    float u = cfg->kt_n_Nm_A * cur_A - cfg->j_n_kgm2 * acc;
    st->tau_dis_Nm += lpf_alpha(&cfg->lpf_dis, m) * (u - st->tau_dis_Nm);
    float fric = cfg->fric_viscous_Nm_s_rad * vel_rad_s;
    if (vel_rad_s > 0.0f) {
        fric += cfg->fric_coulomb_Nm;
    } else if (vel_rad_s < 0.0f) {
        fric -= cfg->fric_coulomb_Nm;
    }
    st->tau_reac_Nm += lpf_alpha(&cfg->lpf_reac, m) * (u - fric - st->tau_reac_Nm);
}
