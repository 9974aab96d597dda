/* test_enc.c: encoder counting (firmware/core/enc.c). */
#include "ad_test.h"
#include "enc.h"

static uint32_t lcg_state = 12345u;
static uint32_t lcg(void)
{
    lcg_state = lcg_state * 1664525u + 1013904223u;
    return lcg_state;
}

/* Wide count follows a motion crossing the 16-bit wrap many times, both ways. */
static void test_extension_wraps(void)
{
    static const int32_t steps[] = {1000, -1000, 32767, -32767, 1, -1};
    for (unsigned s = 0; s < sizeof steps / sizeof steps[0]; s++) {
        enc_state_t st;
        int64_t truth = 0;
        uint16_t hw0 = 65530u;
        enc_reset(&st, hw0);
        unsigned bad = 0;
        for (int i = 0; i < 700; i++) {
            truth += steps[s];
            int32_t d = enc_update_hw16(&st, (uint16_t)(hw0 + (uint64_t)truth));
            if (d != steps[s] || st.pos_counts != truth) {
                bad++;
            }
        }
        AD_CHECK_EQ_INT(bad, 0);
        AD_CHECK(st.pos_counts == truth);
    }
}

/* Random steps below half the counter range: no count is ever lost. */
static void test_extension_random(void)
{
    enc_state_t st;
    int64_t truth = -5;
    enc_reset(&st, (uint16_t)truth);
    unsigned bad = 0;
    for (int i = 0; i < 100000; i++) {
        int32_t step = (int32_t)(lcg() % 65535u) - 32767; /* -32767..32767 */
        truth += step;
        (void)enc_update_hw16(&st, (uint16_t)(uint64_t)(truth + 5 - 5));
        if (st.pos_counts != truth + 5) {
            bad++;
        }
    }
    AD_CHECK_EQ_INT(bad, 0);
}

/* Software x4 decoder: Gray sequence both ways, illegal transitions counted. */
static void test_quadrature(void)
{
    static const uint8_t gray[4] = {0u, 1u, 3u, 2u}; /* A<<1|B */
    enc_state_t st;
    enc_reset(&st, 0u);
    int32_t sum = 0;
    (void)enc_quad_sample(&st, false, false);
    for (int i = 1; i <= 400; i++) {
        uint8_t s = gray[i & 3];
        sum += enc_quad_sample(&st, (s & 2u) != 0u, (s & 1u) != 0u);
        sum += enc_quad_sample(&st, (s & 2u) != 0u, (s & 1u) != 0u); /* repeated sample: no edge */
    }
    AD_CHECK_EQ_INT(sum, 400);
    AD_CHECK(st.pos_counts == 400);
    for (int i = 399; i >= 0; i--) {
        uint8_t s = gray[i & 3];
        (void)enc_quad_sample(&st, (s & 2u) != 0u, (s & 1u) != 0u);
    }
    AD_CHECK(st.pos_counts == 0);
    AD_CHECK_EQ_INT(st.illegal_transitions, 0);
    /* at state 00: jump to 11 (both lines) is illegal, counts nothing */
    AD_CHECK_EQ_INT(enc_quad_sample(&st, true, true), 0);
    AD_CHECK_EQ_INT(st.illegal_transitions, 1);
    AD_CHECK(st.pos_counts == 0);
    /* from 11 the next legal edge counts again: 11 -> 10 is +1 */
    AD_CHECK_EQ_INT(enc_quad_sample(&st, true, false), 1);
    AD_CHECK(st.pos_counts == 1);
}

static void test_index(void)
{
    enc_config_t cfg = {.counts_per_rev = 2000u, .gear_ratio = 1.0f, .index_tolerance_counts = 2u};
    AD_CHECK_EQ_INT(enc_configure(&cfg), 0);
    enc_state_t st;
    enc_reset(&st, 100u);
    (void)enc_update_hw16(&st, 150u);
    AD_CHECK(enc_index(&cfg, &st, 140u)); /* first index: reference at wide 40 */
    AD_CHECK(st.index_pos_counts == 40);
    int64_t truth = 50;
    for (int i = 0; i < 30; i++) { /* five revolutions forward, across the wrap */
        truth += 333;
        (void)enc_update_hw16(&st, (uint16_t)(100 + truth));
    }
    AD_CHECK(enc_index(&cfg, &st, (uint16_t)(100 + 40 + 5 * 2000 + 1))); /* within tolerance */
    AD_CHECK(!enc_index(&cfg, &st, (uint16_t)(100 + 40 + 5 * 2000 + 10))); /* 10 counts lost */
    AD_CHECK_EQ_INT(st.index_errors, 1);
    /* negative revolutions count as well */
    for (int i = 0; i < 60; i++) {
        truth -= 333;
        (void)enc_update_hw16(&st, (uint16_t)(100 + truth));
    }
    AD_CHECK(enc_index(&cfg, &st, (uint16_t)(100 + 40 - 5 * 2000)));
    AD_CHECK_EQ_INT(st.index_errors, 1);
}

/* Index check far from the reference (beyond 2^32 counts, both signs, up to
 * the largest counts_per_rev): the 32-bit modulo agrees with the tolerance rule. */
static void test_index_far(void)
{
    static const uint32_t cprs[] = {4u, 2000u, 8191u, 16777216u};
    static const int64_t revs[] = {1, -1, 1048576, -1048577, 4000000000LL, -4000000001LL};
    for (unsigned c = 0u; c < sizeof cprs / sizeof cprs[0]; c++) {
        enc_config_t cfg = {.counts_per_rev = cprs[c], .gear_ratio = 1.0f, .index_tolerance_counts = 1u};
        AD_CHECK_EQ_INT(enc_configure(&cfg), 0);
        for (unsigned k = 0u; k < sizeof revs / sizeof revs[0]; k++) {
            for (int e = -2; e <= 2; e++) {
                if (cprs[c] == 4u && (e == 2 || e == -2)) {
                    continue; /* half a revolution: either side */
                }
                enc_state_t st;
                enc_reset(&st, 0u);
                st.index_seen = true;
                st.index_pos_counts = -123456789;
                st.pos_counts = st.index_pos_counts + revs[k] * (int64_t)cprs[c] + e;
                bool ok = enc_index(&cfg, &st, 0u);
                AD_CHECK(ok == (e >= -1 && e <= 1));
                AD_CHECK_EQ_INT(st.index_errors, ok ? 0 : 1);
            }
        }
    }
    enc_config_t big = {.counts_per_rev = ENC_MAX_COUNTS_PER_REV + 1u, .gear_ratio = 1.0f};
    AD_CHECK_EQ_INT(enc_configure(&big), -1);
}

static void test_radians(void)
{
    enc_config_t cfg = {.counts_per_rev = 2000u, .gear_ratio = 10.0f, .index_tolerance_counts = 0u};
    AD_CHECK_EQ_INT(enc_configure(&cfg), 0);
    enc_state_t st;
    enc_reset(&st, 0u);
    st.pos_counts = 500;
    AD_CHECK_NEAR(enc_pos_rad(&cfg, &st), 1.5707963f, 1e-6f);
    AD_CHECK_NEAR(enc_joint_pos_rad(&cfg, &st), 0.15707963f, 1e-7f);
    st.pos_counts = -2000 * 3 - 1000;
    AD_CHECK_NEAR(enc_pos_rad(&cfg, &st), -7.0f * 3.14159265f, 1e-5f);
    /* far from zero: 1e9 counts = 500000 rev + 0 -> 3141592.65 rad, float rel 1e-7 */
    st.pos_counts = 1000000000LL + 500;
    AD_CHECK_NEAR(enc_pos_rad(&cfg, &st), 3141592.65f + 1.5707963f, 0.5f);
    enc_config_t bad = {.counts_per_rev = 3u, .gear_ratio = 1.0f};
    AD_CHECK_EQ_INT(enc_configure(&bad), -1);
    enc_config_t bad2 = {.counts_per_rev = 2000u, .gear_ratio = 0.0f};
    AD_CHECK_EQ_INT(enc_configure(&bad2), -1);
    enc_zero(&st);
    AD_CHECK(st.pos_counts == 0);
}

AD_TEST_MAIN(test_extension_wraps(), test_extension_random(), test_quadrature(),
             test_index(), test_index_far(), test_radians())
