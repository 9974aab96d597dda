/* test_vel.c: velocity estimators (firmware/core/vel.c), thesis 5.5-5.8. */
#include "ad_test.h"
#include "vel.h"

static vel_state_t st; /* 2 kB ring: static, not on a small target stack */

static vel_config_t make_cfg(vel_method_t m, uint32_t window, uint32_t n_opt)
{
    vel_config_t c = {0};
    c.method = m;
    c.counts_per_rev = 2000u;
    c.dt_s = 100e-6f;
    c.window_samples = window;
    c.max_acc_rad_s2 = 0.0f;
    c.n_opt_samples = n_opt;
    c.cancel_alternate = true;
    return c;
}

/* Position in counts at sample i of a constant speed v counts/sample with phase
 * ph (exact integer arithmetic: v = num/den). */
static int64_t pos_rational(int64_t i, int64_t num, int64_t den, int64_t ph)
{
    int64_t x = i * num + ph;
    return x >= 0 ? x / den : -((-x + den - 1) / den);
}

static void test_n_opt(void)
{
    /* eq. 5.49 with the thesis's Table 5.4 case: P = 500, T_s = 50 us, A_max = 90 */
    AD_CHECK_EQ_INT(vel_n_opt(500u, 50e-6f, 90.0f), 237);
    /* hand: 2 pi / (2000 * 1e-8 * 100) = 3141.6, sqrt = 56.05, + 1 -> 57 */
    AD_CHECK_EQ_INT(vel_n_opt(2000u, 100e-6f, 100.0f), 57);
    vel_config_t c = make_cfg(VEL_METHOD_S, 10u, 1u);
    c.max_acc_rad_s2 = 100.0f;
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    AD_CHECK_EQ_INT(c.n_opt, 57);
    AD_CHECK_EQ_INT(c.ring_n, 57);
    /* unit velocity w_u = 2 pi / (P T_s) = 31.4159 rad/s */
    AD_CHECK_NEAR(c.unit_vel_rad_s, 31.415926f, 1e-3f);
    vel_config_t bad = make_cfg(VEL_METHOD_M, 0u, 1u);
    AD_CHECK_EQ_INT(vel_configure(&bad), -1);
    bad = make_cfg(VEL_METHOD_M, VEL_RING_LEN + 1u, 1u);
    AD_CHECK_EQ_INT(vel_configure(&bad), -1);
}

/* M method (eq. 5.28): exact when the window spans whole periods of the count
 * pattern; otherwise within Q_V = w_u / n (5.29). */
static void test_m_method(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_M, 8u, 1u);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    int64_t prev = 0;
    float worst = 0.0f;
    for (int64_t i = 1; i <= 400; i++) { /* 0.25 counts/sample, period 4 divides n = 8 */
        int64_t p = pos_rational(i, 1, 4, 1);
        AD_CHECK(vel_update(&c, &st, (int32_t)(p - prev)));
        prev = p;
        if (i > 8) {
            float e = fabsf(st.vel_rad_s - 0.25f * c.unit_vel_rad_s);
            worst = e > worst ? e : worst;
        }
    }
    AD_CHECK_NEAR(worst, 0.0f, 1e-4f);
    AD_CHECK_NEAR(vel_age_samples(&st), 4.0f, 0.0f);
    /* 0.37 counts/sample: error bounded by w_u / n */
    vel_reset(&st);
    prev = 0;
    worst = 0.0f;
    for (int64_t i = 1; i <= 4000; i++) {
        int64_t p = pos_rational(i, 37, 100, 13);
        (void)vel_update(&c, &st, (int32_t)(p - prev));
        prev = p;
        if (i > 8) {
            float e = fabsf(st.vel_rad_s - 0.37f * c.unit_vel_rad_s);
            worst = e > worst ? e : worst;
        }
    }
    AD_CHECK(worst <= c.unit_vel_rad_s / 8.0f + 1e-4f);
    AD_CHECK(worst > 0.0f);
}

/* T method (eq. 5.32): exact at a constant speed whose pulse interval is a whole
 * number of samples; updated only on samples with a count. */
static void test_t_method(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_T, 1u, 1000u);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    int64_t prev = 0;
    unsigned updates = 0, bad = 0;
    for (int64_t i = 1; i <= 700; i++) {
        int64_t p = pos_rational(i, -1, 7, 0); /* -1/7 count per sample */
        if (vel_update(&c, &st, (int32_t)(p - prev))) {
            updates++;
            if (updates > 1 && fabsf(st.vel_rad_s + c.unit_vel_rad_s / 7.0f) > 1e-4f) {
                bad++;
            }
        }
        prev = p;
    }
    AD_CHECK_EQ_INT(updates, 100);
    AD_CHECK_EQ_INT(bad, 0);
    /* compulsory measurement: no pulse for n_c samples -> M average over n_c (0) */
    c = make_cfg(VEL_METHOD_T, 1u, 50u);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    (void)vel_update(&c, &st, 1);
    (void)vel_update(&c, &st, 0);
    (void)vel_update(&c, &st, 1); /* T: 1 count in 2 samples */
    AD_CHECK_NEAR(st.vel_rad_s, 0.5f * c.unit_vel_rad_s, 1e-3f);
    int n_until = 0;
    while (st.vel_rad_s != 0.0f && n_until < 200) {
        (void)vel_update(&c, &st, 0);
        n_until++;
    }
    AD_CHECK_EQ_INT(n_until, 50);
    AD_CHECK_EQ_INT(st.compulsory, 1);
    /* the pulse after a long pause uses the whole interval (T method) */
    for (int k = 0; k < 148; k++) {
        (void)vel_update(&c, &st, 0);
    }
    AD_CHECK(vel_update(&c, &st, 1));
    AD_CHECK_NEAR(st.vel_rad_s, c.unit_vel_rad_s / 199.0f, 1e-4f);
}

/* S method: at constant speeds over the whole range, every measurement lies
 * within the T-method resolution 5.37, Q_V = w_u / (m_s (m_s - 1)), m_s its
 * window; speeds given as rational counts per sample (num/den). With a shortest
 * window the bound holds with m_s the whole (longer) window. */
static void check_s_bound(uint32_t s_min)
{
    static const int64_t speeds[][2] = {
        {3, 100}, {1, 7}, {37, 100}, {1, 2}, {61, 100}, {9, 10}, {97, 100}, {103, 100},
        {3, 2}, {177, 100}, {201, 100}, {299, 100}, {311, 100}, {490, 100}, {-37, 100}, {-251, 100},
        {500, 997}, {2003, 1000},
    };
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, VEL_RING_LEN);
    c.s_min_window = s_min;
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    for (unsigned s = 0; s < sizeof speeds / sizeof speeds[0]; s++) {
        int64_t num = speeds[s][0], den = speeds[s][1];
        float v = (float)num / (float)den * c.unit_vel_rad_s;
        vel_reset(&st);
        int64_t prev = pos_rational(0, num, den, 7);
        unsigned checked = 0, bad = 0, compulsory = 0;
        float worst_ratio = 0.0f;
        for (int64_t i = 1; i <= 30000; i++) {
            int64_t p = pos_rational(i, num, den, 7);
            uint32_t comp0 = st.compulsory;
            bool up = vel_update(&c, &st, (int32_t)(p - prev));
            prev = p;
            if (!up || i < 3000) {
                continue;
            }
            if (st.compulsory != comp0) {
                compulsory++;
                continue;
            }
            float m = (float)st.window;
            float q = m >= 2.0f ? c.unit_vel_rad_s / (m * (m - 1.0f)) : c.unit_vel_rad_s;
            if (s_min > 1u) {
                /* both ends are alterations: the count phase at each end lies within
                 * d = distance of the speed to the base multiple, so |e| < w_u d / m
                 * (the same argument gives 5.37 for the pure method, d <= 1/(m-1)) */
                int64_t a = num < 0 ? -num : num;
                float f = (float)(a % den) / (float)den;
                float d = f < 0.5f ? f : 1.0f - f;
                q = c.unit_vel_rad_s * d / m;
            }
            float e = fabsf(st.vel_rad_s - v);
            checked++;
            if (st.window < s_min) {
                bad++;
            }
            if (e > q * 1.0001f + 1e-5f) {
                bad++;
            }
            if (e / q > worst_ratio) {
                worst_ratio = e / q;
            }
        }
        if (bad != 0u || checked == 0u) {
            printf("speed %lld/%lld: %u of %u beyond 5.37 (worst %.3f of Q_V)\n", (long long)num,
                   (long long)den, bad, checked, (double)worst_ratio);
        }
        AD_CHECK(checked > 0u);
        AD_CHECK_EQ_INT(bad, 0);
        AD_CHECK_EQ_INT(compulsory, 0);
        AD_CHECK_EQ_INT(st.cancellations, 0);
    }
}

static void test_s_bound(void)
{
    check_s_bound(1u);
    check_s_bound(10u);
    check_s_bound(32u);
}

/* S method, mean error of the held output at constant speed (no steady bias).
 * Speeds 0.05 .. 5 w_u (40, geometric, off simple fractions by 0.073 %, both
 * directions), 30000 samples each, mean of the output after 3000 samples.
 * Bound, from 5.37: a window of W samples runs between two alterations, and at
 * each of them the count phase lies within f of the edge (f: the speed's
 * distance to the nearest multiple of w_u, in units), so every measurement is
 * within w_u f / W; for a window of one alteration interval (W = m_s >= 1/f - 1)
 * that is at most 5.37's w_u / (m_s (m_s - 1)). The time average of the held
 * output is a weighted mean of measurements, so |mean| <= w_u f / W_min with
 * W_min = max(s_min_window, floor(1/f)). Where the alteration interval 1/f is
 * longer than n_c the compulsory measurement (M over n_c samples) holds the
 * output, and the bound is its own, w_u f <= w_u / n_c (5.29 at n = n_opt).
 * The pure method's measured mean error comes from holding each window's value
 * over the NEXT interval, whose length is anti-correlated with the window's
 * error (2.6 w_u: windows of 2 and 3 samples read 2.5 and 2.667 w_u and are
 * held 3 and 2 samples: mean 2.567 w_u, -1.05 rad/s); windows of several
 * alteration intervals (vel_s_min_window_samples) make that correlation small:
 * the sweep's mean |error| must drop at least 10 times from s_min 1 to 32. */
static double s_mean_error_sweep(uint32_t s_min, double *worst_ratio)
{
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, 57u);
    c.s_min_window = s_min;
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    const double wu = (double)c.unit_vel_rad_s;
    double sum_abs = 0.0;
    unsigned n_speeds = 0u;
    *worst_ratio = 0.0;
    for (int k = 0; k < 40; k++) {
        for (int dir = -1; dir <= 1; dir += 2) {
            double v = 0.05 * pow(100.0, (double)k / 39.0) * 1.0007314 * (double)dir; /* counts/sample */
            vel_reset(&st);
            int64_t prev = (int64_t)floor(0.3137);
            double acc = 0.0;
            unsigned n = 0u;
            for (int64_t i = 1; i <= 30000; i++) {
                int64_t p = (int64_t)floor(v * (double)i + 0.3137);
                (void)vel_update(&c, &st, (int32_t)(p - prev));
                prev = p;
                if (i > 3000) {
                    acc += (double)st.vel_rad_s;
                    n++;
                }
            }
            double e = acc / (double)n - v * wu;
            double av = fabs(v);
            double f = fabs(av - floor(av + 0.5));
            double w_min = floor(1.0 / f);
            double bound;
            if (w_min > 57.0) {
                bound = wu * f;
            } else {
                bound = wu * f / (w_min > (double)s_min ? w_min : (double)s_min);
            }
            double r = fabs(e) / bound;
            if (r > 1.0) {
                printf("s_min %u, speed %.5f w_u: mean error %.5f rad/s beyond %.5f\n", (unsigned)s_min, v, e,
                       bound);
            }
            *worst_ratio = r > *worst_ratio ? r : *worst_ratio;
            sum_abs += fabs(e);
            n_speeds++;
        }
    }
    return sum_abs / (double)n_speeds;
}

static void test_s_mean_error(void)
{
    double r1, r32;
    double m1 = s_mean_error_sweep(1u, &r1);
    double m32 = s_mean_error_sweep(32u, &r32);
    printf("S mean error over 80 constant speeds: s_min 1: mean |e| %.4f rad/s (worst %.2f of bound), "
           "s_min 32: %.4f rad/s (worst %.2f of bound)\n", m1, r1, m32, r32);
    AD_CHECK(r1 <= 1.0);
    AD_CHECK(r32 <= 1.0);
    AD_CHECK(m32 * 10.0 <= m1);
}

/* S method at an exact multiple of unit velocity: never an alteration, the
 * compulsory measurement gives the exact value. */
static void test_s_multiple(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, 40u);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    for (int i = 0; i < 400; i++) {
        (void)vel_update(&c, &st, 2);
    }
    AD_CHECK_NEAR(st.vel_rad_s, 2.0f * c.unit_vel_rad_s, 1e-3f);
    AD_CHECK(st.compulsory >= 8u);
}

/* Cancellation of alternate alterations (5.7.1): micro-oscillation across a count
 * edge at standstill and at one unit velocity. Each excursion shows as a T-method
 * measurement over the whole quiet interval (tiny, w_u / m_s) until its return
 * cancels it; after every pair the estimate is the exact base value again.
 * Without the cancellation the estimate jumps by a large part of w_u (by
 * about w_u / s_min with a longer shortest window). */
static void check_s_cancellation(uint32_t s_min)
{
    static const int8_t osc[] = {0, 0, 0, 1, 0, -1, 0, 0, 0, 0, 1, -1, 0, 1, 0, 0, -1, 0, 0, 0};
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, 57u);
    c.s_min_window = s_min;
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    for (int cancel = 1; cancel >= 0; cancel--) {
        c.cancel_alternate = cancel != 0;
        for (int base = 0; base <= 1; base++) {
            vel_reset(&st);
            for (int i = 0; i < 200; i++) { /* settle at the base speed */
                (void)vel_update(&c, &st, base);
            }
            float worst = 0.0f, worst_end = 0.0f;
            for (int r = 0; r < 50; r++) {
                for (unsigned i = 0; i < sizeof osc; i++) {
                    (void)vel_update(&c, &st, base + osc[i]);
                    float e = fabsf(st.vel_rad_s - (float)base * c.unit_vel_rad_s);
                    worst = e > worst ? e : worst;
                }
                float e_end = fabsf(st.vel_rad_s - (float)base * c.unit_vel_rad_s);
                worst_end = e_end > worst_end ? e_end : worst_end;
            }
            if (cancel) {
                AD_CHECK_NEAR(worst_end, 0.0f, 1e-4f);
                AD_CHECK(worst < c.unit_vel_rad_s / 150.0f);
                AD_CHECK(st.cancellations >= 150u);
            } else {
                /* each disordered count moves a window of >= s_min samples by 1 */
                float jump = s_min > 1u ? 0.5f / (float)s_min : 0.2f;
                AD_CHECK(worst > jump * c.unit_vel_rad_s);
            }
        }
    }
}

static void test_s_cancellation(void)
{
    check_s_cancellation(1u);
    check_s_cancellation(32u);
}

/* A shortest window longer than the stored alterations reach: the window runs
 * back VEL_ALT_LEN - 1 alterations (ring of window starts wrapping), never more,
 * and the measurements keep the bound w_u f / W. */
static void test_s_long_min_window(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, 57u);
    c.s_min_window = 1000u;
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    const int64_t num = 49, den = 100; /* 0.49 counts/sample: alterations every 2 samples */
    int64_t prev = pos_rational(0, num, den, 3);
    unsigned bad = 0u, checked = 0u;
    for (int64_t i = 1; i <= 20000; i++) {
        int64_t p = pos_rational(i, num, den, 3);
        uint32_t comp0 = st.compulsory;
        bool up = vel_update(&c, &st, (int32_t)(p - prev));
        prev = p;
        if (!up || i < 2000 || st.compulsory != comp0) {
            continue;
        }
        checked++;
        float e = fabsf(st.vel_rad_s - 0.49f * c.unit_vel_rad_s);
        if (st.window > (VEL_ALT_LEN - 1u) * 3u || st.window < (VEL_ALT_LEN - 1u) * 2u - 2u ||
            e > c.unit_vel_rad_s * 0.49f / (float)st.window * 1.0001f + 1e-5f) {
            bad++;
        }
    }
    AD_CHECK(checked > 1000u);
    AD_CHECK_EQ_INT(bad, 0);
}

/* A genuine reversal costs one absorbed pair; the new direction is then measured. */
static void test_s_reversal(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_S, 1u, VEL_RING_LEN);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    for (int k = 0; k < 20; k++) { /* +1 count every 10 samples */
        for (int i = 0; i < 9; i++) {
            (void)vel_update(&c, &st, 0);
        }
        (void)vel_update(&c, &st, 1);
    }
    AD_CHECK_NEAR(st.vel_rad_s, 0.1f * c.unit_vel_rad_s, 1e-4f);
    for (int k = 0; k < 20; k++) { /* then -1 count every 10 samples */
        for (int i = 0; i < 9; i++) {
            (void)vel_update(&c, &st, 0);
        }
        (void)vel_update(&c, &st, -1);
    }
    AD_CHECK_NEAR(st.vel_rad_s, -0.1f * c.unit_vel_rad_s, 1e-4f);
    AD_CHECK_EQ_INT(st.cancellations, 1);
}

/* M/T: the window closes on the first count after n samples. */
static void test_mt(void)
{
    vel_config_t c = make_cfg(VEL_METHOD_MT, 10u, 100u);
    AD_CHECK_EQ_INT(vel_configure(&c), 0);
    vel_reset(&st);
    int64_t prev = 0;
    unsigned bad = 0, updates = 0;
    for (int64_t i = 1; i <= 3000; i++) {
        int64_t p = pos_rational(i, 2, 7, 0); /* counts every 3 or 4 samples */
        if (vel_update(&c, &st, (int32_t)(p - prev))) {
            updates++;
            if (i > 100) {
                if (st.window < 10u || st.window > 14u) {
                    bad++;
                }
                float m = (float)st.window;
                if (fabsf(st.vel_rad_s - 2.0f / 7.0f * c.unit_vel_rad_s) > c.unit_vel_rad_s * 2.0f / (m * m)) {
                    bad++;
                }
            }
        }
        prev = p;
    }
    AD_CHECK(updates > 200u);
    AD_CHECK_EQ_INT(bad, 0);
}

AD_TEST_MAIN(test_n_opt(), test_m_method(), test_t_method(), test_s_bound(), test_s_mean_error(), test_s_multiple(),
             test_s_cancellation(), test_s_long_min_window(), test_s_reversal(), test_mt())
