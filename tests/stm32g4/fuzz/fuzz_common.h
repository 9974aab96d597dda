/* fuzz_common.h: invariants shared by the drive fuzz harnesses. */
#ifndef FUZZ_COMMON_H
#define FUZZ_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <string.h>

#include "drv.h"
#include "fake_port.h"

#define FUZZ_REQUIRE(cond)                                                  \
    do {                                                                    \
        if (!(cond)) {                                                      \
            fprintf(stderr, "invariant failed: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
            abort();                                                        \
        }                                                                   \
    } while (0)

/* Puts a freshly initialised drive in *drv / *port: drv_init runs once, every
 * later input starts from a byte copy of that state (fast and deterministic). */
static inline void fuzz_fresh_drive(drv_t *drv, struct ad_port_ctx *port)
{
    static drv_t pristine;
    static struct ad_port_ctx pristine_port;
    static int ready;
    if (!ready) {
        fake_reset(&pristine_port);
        if (drv_init(&pristine, &pristine_port) != 0)
            abort();
        ready = 1;
    }
    memcpy(port, &pristine_port, sizeof *port);
    memcpy(drv, &pristine, sizeof *drv);
    drv->port = port;
}

static inline void fuzz_check_drive(const drv_t *d, float cur_written_A)
{
    FUZZ_REQUIRE(d->state <= AD_DRIVE_STATE_BOOTLOADER);
    int li = ad_param_index(AD_PARAM_CURRENT_LIMIT_A);
    FUZZ_REQUIRE(li >= 0);
    float lim_max = ad_param_table[li].max.f32;
    FUZZ_REQUIRE(isfinite(cur_written_A));
    FUZZ_REQUIRE(fabsf(cur_written_A) <= lim_max * 1.0001f);
    for (unsigned k = 0; k < AD_PARAM_COUNT; k++) {
        const ad_param_desc_t *p = &ad_param_table[k];
        ad_pvalue_t v = d->values[k];
        if (p->type == AD_PTYPE_U32)
            FUZZ_REQUIRE(v.u32 >= p->min.u32 && v.u32 <= p->max.u32);
        else if (p->type == AD_PTYPE_I32)
            FUZZ_REQUIRE(v.i32 >= p->min.i32 && v.i32 <= p->max.i32);
        else
            FUZZ_REQUIRE(!isnan(v.f32) && v.f32 >= p->min.f32 && v.f32 <= p->max.f32);
    }
}

#endif
