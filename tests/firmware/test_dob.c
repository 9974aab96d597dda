/* test_dob.c: fluctuant-time LPF (eq. 5.41), disturbance and reaction torque
 * observers (eq. 5.5, Fig. 5-19), acceleration control with the clamp. */
#include <inttypes.h>

#include "ad_test.h"
#include "dob.h"
#include "lpf.h"

static dob_state_t st;

static dob_config_t make_cfg(void)
{
    dob_config_t c = {0};
    c.j_n_kgm2 = 0.003f;
    c.kt_n_Nm_A = 0.0603f;
    c.g_v_rad_s = 300.0f;
    c.g_dis_rad_s = 200.0f;
    c.g_reac_rad_s = 100.0f;
    c.dt_s = 100e-6f;
    c.fric_coulomb_Nm = 0.01f;
    c.fric_viscous_Nm_s_rad = 0.001f;
    c.cur_limit_A = 5.0f;
    c.use_desired_input = true;
    return c;
}

/* lpf_alpha(m) = 1 - exp(-G m T) for every m the table covers (eq. 5.41). */
static void test_lpf_table(void)
{
    lpf_table_t t;
    lpf_configure(&t, 500.0f, 100e-6f);
    float worst = 0.0f;
    for (uint32_t m = 1u; m <= LPF_MAX_STEPS; m++) {
        float ref = 1.0f - expf(-500.0f * 100e-6f * (float)m);
        float e = fabsf(lpf_alpha(&t, m) - ref);
        worst = e > worst ? e : worst;
    }
    AD_CHECK_NEAR(worst, 0.0f, 3e-6f);
    /* hand: G T = 0.05 -> 1 - e^-0.05 = 0.048771 */
    AD_CHECK_NEAR(lpf_alpha(&t, 1u), 0.0487706f, 1e-6f);
    AD_CHECK_NEAR(lpf_alpha(&t, 100000u), 1.0f, 1e-6f); /* clamped, fully settled */
}

/* Constant velocity, a current step: u = K_tn I, so tau^ is the step response of
 * G_dis/(s+G_dis) G_v/(s+G_v) (eq. 5.5, both paths filtered):
 *   tau^(t) = K_tn I (1 - (G_d e^{-G_v t} - G_v e^{-G_d t}) / (G_d - G_v))
 * exactly at the update instants, whatever the update intervals (the fluctuant
 * form is exact for held inputs); and the double-pole limit when G_d = G_v:
 *   tau^(t) = K_tn I (1 - (1 + G t) e^{-G t}). */
static void test_step_response(void)
{
    for (int equal = 0; equal <= 1; equal++) {
        dob_config_t c = make_cfg();
        if (equal) {
            c.g_v_rad_s = c.g_dis_rad_s;
        }
        AD_CHECK_EQ_INT(dob_configure(&c), 0);
        const double gd = c.g_dis_rad_s, gv = c.g_v_rad_s;
        static const uint32_t intervals[] = {1u, 7u, 37u};
        for (unsigned k = 0; k < 3; k++) {
            dob_reset(&st);
            dob_input(&st, 0.0f);
            dob_update(&c, &st, 1.0f, 0u); /* primes at t = 0 */
            uint32_t n = 0;
            float worst = 0.0f;
            while (n < 400u) {
                for (uint32_t i = 0; i < intervals[k]; i++) {
                    dob_input(&st, 2.0f);
                    n++;
                }
                dob_update(&c, &st, 1.0f, 0u);
                double t = 100e-6 * (double)n, r;
                if (equal) {
                    r = 1.0 - (1.0 + gd * t) * exp(-gd * t);
                } else {
                    r = 1.0 - (gd * exp(-gv * t) - gv * exp(-gd * t)) / (gd - gv);
                }
                float e = fabsf(st.tau_dis_Nm - (float)(0.0603 * 2.0 * r));
                worst = e > worst ? e : worst;
            }
            AD_CHECK_NEAR(worst, 0.0f, 3e-6f);
        }
    }
}

/* Rigid plant J a = K I - tau_l, true velocity sampled (window 1): the observer
 * converges to tau_l; the reaction observer to tau_l less the friction model. */
static void test_plant_disturbance(void)
{
    dob_config_t c = make_cfg();
    AD_CHECK_EQ_INT(dob_configure(&c), 0);
    dob_reset(&st);
    float w = 2.0f, tau_l = 0.04f;
    for (int i = 0; i < 20000; i++) { /* 2 s */
        float cur = 1.0f + 0.5f * sinf(0.0005f * (float)i); /* 5 rad/s, well inside G_v */
        w += (0.0603f * cur - tau_l) / 0.003f * 100e-6f;
        dob_input(&st, cur);
        dob_update(&c, &st, w, 1u);
    }
    AD_CHECK_NEAR(st.tau_dis_Nm, tau_l, 1e-3f);
    float fric = 0.01f * (w > 0.0f ? 1.0f : -1.0f) + 0.001f * w;
    AD_CHECK_NEAR(st.tau_reac_Nm, tau_l - fric, 1e-3f);
    AD_CHECK(w > 10.0f); /* it did accelerate: the test exercised s w */
}

/* Measurements that average a window (S method): the current is paired with the
 * window centres, so a varying current is not read as a disturbance. */
static void test_window_pairing(void)
{
    dob_config_t c = make_cfg();
    c.g_v_rad_s = 30000.0f; /* w_f = w: isolates the pairing */
    AD_CHECK_EQ_INT(dob_configure(&c), 0);
    dob_reset(&st);
    /* plant integrated in double: the observer, not the test's rounding, is checked */
    const double J = 0.003, K = 0.0603, tau_l = 0.02, T = 100e-6;
    double w = 0.0, pos = 0.0, pos_at_last = 0.0;
    uint32_t last = 0u, worst_i = 0u;
    float worst = 0.0f;
    for (uint32_t i = 1u; i <= 30000u; i++) {
        float cur = 0.8f * sinf(0.002f * (float)i) + 0.4f;
        double a = (K * (double)cur - tau_l) / J;
        pos += w * T + 0.5 * a * T * T;
        w += a * T;
        dob_input(&st, cur);
        uint32_t m = 17u + (i / 1000u) % 13u; /* fluctuant windows 17..29 samples */
        if (i - last >= m) {
            double v_mean = (pos - pos_at_last) / ((double)(i - last) * T); /* window mean */
            dob_update(&c, &st, (float)v_mean, i - last);
            last = i;
            pos_at_last = pos;
            if (i > 5000u) {
                float e = fabsf(st.tau_dis_Nm - (float)tau_l);
                if (e > worst) {
                    worst = e;
                    worst_i = i;
                }
            }
        }
    }
    if (worst > 2e-3f) {
        printf("pairing: worst %.5f N.m at sample %" PRIu32 "\n", (double)worst, worst_i);
    }
    AD_CHECK_NEAR(worst, 0.0f, 2e-3f);
}

/* I_ref = (J_n / K_tn) a_ref + tau^ / K_tn, clamped at +-limit with the flag. */
static void test_acc_control(void)
{
    dob_config_t c = make_cfg();
    AD_CHECK_EQ_INT(dob_configure(&c), 0);
    dob_reset(&st);
    bool cl = true;
    st.tau_dis_Nm = 0.0603f; /* 1 A worth of disturbance */
    float i = dob_cur_ref_A(&c, &st, 10.0f, &cl);
    AD_CHECK_NEAR(i, 0.003f / 0.0603f * 10.0f + 1.0f, 1e-5f);
    AD_CHECK(!cl);
    i = dob_cur_ref_A(&c, &st, 1.0e4f, &cl);
    AD_CHECK_NEAR(i, 5.0f, 0.0f);
    AD_CHECK(cl);
    i = dob_cur_ref_A(&c, &st, -1.0e4f, &cl);
    AD_CHECK_NEAR(i, -5.0f, 0.0f);
    AD_CHECK(cl);
    i = dob_cur_ref_A(&c, &st, NAN, &cl);
    AD_CHECK_NEAR(i, 0.0f, 0.0f);
    AD_CHECK(cl);
    c.cur_limit_A = 0.0f;
    i = dob_cur_ref_A(&c, &st, 10.0f, &cl);
    AD_CHECK_NEAR(i, 0.0f, 0.0f);
    dob_config_t bad = make_cfg();
    bad.kt_n_Nm_A = 0.0f;
    AD_CHECK_EQ_INT(dob_configure(&bad), -1);
}

/* Nominal plant (J a = K I, no load), current sine at 300 rad/s: the estimate
 * must stay near 0. Reading eq. 5.5 with G_v on the velocity path only, the
 * current leaked into it as G_dis/(s+G_dis) s/(s+G_v) (0.392 of K I here); with
 * the filter on both paths only the test's half-sample offset between the
 * plant's end-of-sample velocity and the window-centre pairing remains
 * (w T / 2 = 0.015). */
static void test_no_current_leak(void)
{
    dob_config_t c = make_cfg();
    AD_CHECK_EQ_INT(dob_configure(&c), 0);
    dob_reset(&st);
    const double J = 0.003, K = 0.0603, T = 100e-6, wf = 300.0;
    double w = 0.0;
    float peak = 0.0f;
    for (int i = 0; i < 20000; i++) {
        float cur = (float)sin(wf * T * (double)i);
        w += K * (double)cur / J * T;
        dob_input(&st, cur);
        dob_update(&c, &st, (float)w, 1u);
        if (i > 10000 && fabsf(st.tau_dis_Nm) > peak) {
            peak = fabsf(st.tau_dis_Nm);
        }
    }
    AD_CHECK(peak / 0.0603f < 0.02f);
}

/* Acceleration control closed on the observer (eq. 5.3-5.6, 5.3.2): rigid plant
 * J a = K I - tau_l with a constant load, a_ref = 200 sin(2 pi 20 t) rad/s^2,
 * I = (J/K) a_ref + tau^/K each tick, held over the next sample; velocity
 * measured as the mean over each sample (window 1). With the nominal plant the
 * loop must reproduce a_ref whatever the cutoffs (tau^ = Q tau_l, the
 * acceleration error is (1 - Q) tau_l / J, zero once the load is estimated).
 * Bound: 1 % of the reference's RMS, measured as the plant's mean acceleration
 * over each sample against a_ref at that tick; the held current leaves only
 * its half-sample shift, 2 pi 20 T / 2 = 0.6 %. The reading with G_v on the
 * velocity path only gives a/a_ref - 1 = G_d s / ((s+G_d)(s+G_v) - G_d s):
 * 26 % at 20 Hz with G_d = G_v = 500 rad/s, 91 % with 100 rad/s (a per-sample
 * model of that reading, run in numpy, gave 0.260 and 0.906). */
static void test_acc_tracking_20hz(void)
{
    static const float cutoffs[][2] = {{500.0f, 500.0f}, {100.0f, 100.0f}, {200.0f, 300.0f}, {60.0f, 2000.0f}};
    for (unsigned k = 0; k < sizeof cutoffs / sizeof cutoffs[0]; k++) {
        dob_config_t c = make_cfg();
        c.g_dis_rad_s = cutoffs[k][0];
        c.g_v_rad_s = cutoffs[k][1];
        c.cur_limit_A = 1000.0f;
        AD_CHECK_EQ_INT(dob_configure(&c), 0);
        dob_reset(&st);
        const double J = 0.003, K = 0.0603, T = 100e-6, tau_l = 0.05, PI2 = 6.283185307179586;
        double w = 0.0, se = 0.0, sr = 0.0;
        float cur = 0.0f;
        dob_input(&st, 0.0f);
        dob_update(&c, &st, 0.0f, 1u);
        for (int i = 0; i < 8000; i++) { /* 0.8 s */
            float a_ref = (float)(200.0 * sin(PI2 * 20.0 * T * (double)i));
            bool cl;
            cur = dob_cur_ref_A(&c, &st, a_ref, &cl);
            double a = (K * (double)cur - tau_l) / J;
            double w_mean = w + 0.5 * a * T;
            w += a * T;
            dob_input(&st, cur);
            dob_update(&c, &st, (float)w_mean, 1u);
            if (i >= 3000) {
                double e = a - (double)a_ref;
                se += e * e;
                sr += (double)a_ref * (double)a_ref;
            }
        }
        double rel = sqrt(se / sr);
        printf("acceleration tracking at 20 Hz, G_dis %.0f G_v %.0f rad/s: error %.4f of a_ref RMS\n",
               (double)c.g_dis_rad_s, (double)c.g_v_rad_s, rel);
        AD_CHECK(rel < 0.01);
    }
}

/* Windows longer than the current history (very slow T / S windows) are clamped
 * to the history: the estimate stays finite and converges. */
static void test_long_windows(void)
{
    dob_config_t c = make_cfg();
    AD_CHECK_EQ_INT(dob_configure(&c), 0);
    dob_reset(&st);
    for (int k = 0; k < 40; k++) {
        for (int i = 0; i < 3000; i++) {
            dob_input(&st, 1.0f);
        }
        dob_update(&c, &st, 0.0f, 5000u + (uint32_t)k);
        AD_CHECK(st.tau_dis_Nm == st.tau_dis_Nm && fabsf(st.tau_dis_Nm) < 1.0f);
    }
    AD_CHECK_NEAR(st.tau_dis_Nm, 0.0603f, 1e-4f); /* standing shaft, 1 A: tau^ = K_tn I */
}

AD_TEST_MAIN(test_lpf_table(), test_step_response(), test_plant_disturbance(), test_window_pairing(),
             test_acc_control(), test_no_current_leak(), test_acc_tracking_20hz(),
             test_long_windows())
