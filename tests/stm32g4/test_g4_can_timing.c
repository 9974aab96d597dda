/* test_g4_can_timing.c: FDCAN bit timing at the 170 MHz kernel clock. */
#include "ad_test.h"
#include "g4_can_timing.h"

#define F_CAN 170000000u

static void check_rate(uint32_t rate, const g4_bit_limits_t *lim, uint32_t brp, uint32_t seg1, uint32_t seg2)
{
    g4_bit_timing_t t;
    AD_CHECK(g4_can_timing(F_CAN, rate, 800u, lim, &t));
    AD_CHECK_EQ_INT(t.brp, brp);
    AD_CHECK_EQ_INT(t.seg1, seg1);
    AD_CHECK_EQ_INT(t.seg2, seg2);
    uint32_t ntq = 1u + t.seg1 + t.seg2;
    AD_CHECK_EQ_INT(F_CAN / (t.brp * ntq), rate);       /* exact bit rate */
    AD_CHECK_EQ_INT(F_CAN % (t.brp * ntq), 0);
    AD_CHECK_NEAR(100.0f * (float)(1u + t.seg1) / (float)ntq, 80.0f, 3.0f); /* sample point % */
    AD_CHECK(t.brp <= lim->brp_max && t.seg1 <= lim->seg1_max && t.seg2 <= lim->seg2_max);
    AD_CHECK(t.sjw >= 1u && t.sjw <= t.seg2 && t.sjw <= lim->sjw_max);
}

static void test_documented_rates(void)
{
    check_rate(1000000u, &g4_can_nominal_limits, 1u, 135u, 34u);
    check_rate(500000u, &g4_can_nominal_limits, 2u, 135u, 34u);
    check_rate(5000000u, &g4_can_data_limits, 1u, 26u, 7u);
    check_rate(2000000u, &g4_can_data_limits, 5u, 13u, 3u);
    check_rate(1000000u, &g4_can_data_limits, 5u, 26u, 7u);
}

static void test_impossible_rates_refused(void)
{
    g4_bit_timing_t t;
    AD_CHECK(!g4_can_timing(F_CAN, 0u, 800u, &g4_can_nominal_limits, &t));
    AD_CHECK(!g4_can_timing(F_CAN, 3000000u, 800u, &g4_can_data_limits, &t)); /* 170/3 not integer */
    AD_CHECK(!g4_can_timing(F_CAN, 8000000u, 800u, &g4_can_data_limits, &t));
    AD_CHECK(!g4_can_timing(F_CAN, 1000000u, 400u, &g4_can_nominal_limits, &t)); /* sample point out of range */
}

AD_TEST_MAIN(AD_RUN(test_documented_rates); AD_RUN(test_impossible_rates_refused))
