/* ad_test.h: the project's minimal C test harness (host and Cortex-M4F under QEMU).
 *
 * One test binary = one translation unit that includes this header once per
 * executable (AD_TEST_MAIN defines the counters and main). Prints one line per
 * failure with file:line and a closing line 'N passed, N failed'; exits 1 on
 * any failure. No dynamic memory, printf only (semihosting on the target). */
#ifndef AD_TEST_H
#define AD_TEST_H

#include <stdio.h>
#include <math.h>

extern unsigned ad_test_passed;
extern unsigned ad_test_failed;

#define AD_CHECK(cond)                                                            \
    do {                                                                          \
        if (cond) {                                                               \
            ad_test_passed++;                                                     \
        } else {                                                                  \
            ad_test_failed++;                                                     \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #cond);                \
        }                                                                         \
    } while (0)

/* |actual - expected| <= tol, values printed as float converted explicitly. */
#define AD_CHECK_NEAR(actual, expected, tol)                                       \
    do {                                                                          \
        float ad_a_ = (float)(actual), ad_e_ = (float)(expected), ad_t_ = (float)(tol); \
        if (fabsf(ad_a_ - ad_e_) <= ad_t_) {                                      \
            ad_test_passed++;                                                     \
        } else {                                                                  \
            ad_test_failed++;                                                     \
            printf("FAIL %s:%d: %s = %.9g, expected %.9g +- %.3g\n", __FILE__, __LINE__, \
                   #actual, (double)ad_a_, (double)ad_e_, (double)ad_t_);         \
        }                                                                         \
    } while (0)

#define AD_CHECK_EQ_INT(actual, expected)                                          \
    do {                                                                          \
        long ad_a_ = (long)(actual), ad_e_ = (long)(expected);                    \
        if (ad_a_ == ad_e_) {                                                     \
            ad_test_passed++;                                                     \
        } else {                                                                  \
            ad_test_failed++;                                                     \
            printf("FAIL %s:%d: %s = %ld, expected %ld\n", __FILE__, __LINE__,    \
                   #actual, ad_a_, ad_e_);                                        \
        }                                                                         \
    } while (0)

/* Each test is a void(void) function; list them in AD_TEST_MAIN. */
#define AD_RUN(fn) do { fn(); } while (0)

#define AD_TEST_MAIN(...)                                                         \
    unsigned ad_test_passed = 0u;                                                 \
    unsigned ad_test_failed = 0u;                                                 \
    int main(void)                                                                \
    {                                                                             \
        __VA_ARGS__;                                                              \
        printf("%u passed, %u failed\n", ad_test_passed, ad_test_failed);         \
        return ad_test_failed == 0u ? 0 : 1;                                      \
    }

#endif
