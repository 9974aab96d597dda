/* g4_can_timing.c: see g4_can_timing.h. */
#include "g4_can_timing.h"

const g4_bit_limits_t g4_can_nominal_limits = {512u, 256u, 128u, 128u};
const g4_bit_limits_t g4_can_data_limits = {32u, 32u, 16u, 16u};

bool g4_can_timing(uint32_t clk_hz, uint32_t bit_rate, uint32_t sp_permille, const g4_bit_limits_t *lim,
                   g4_bit_timing_t *out)
{
    if (bit_rate == 0u || sp_permille < 500u || sp_permille > 950u)
        return false;
    for (uint32_t brp = 1u; brp <= lim->brp_max; brp++) {
        if (clk_hz % (brp * bit_rate) != 0u)
            continue;
        uint32_t ntq = clk_hz / (brp * bit_rate);
        if (ntq < 8u || ntq > 1u + (uint32_t)lim->seg1_max + lim->seg2_max)
            continue;
        /* 1 + seg1 = round(ntq * sp) */
        uint32_t before = (ntq * sp_permille + 500u) / 1000u;
        uint32_t seg1 = before - 1u;
        uint32_t seg2 = ntq - before;
        if (seg2 > lim->seg2_max) {
            seg2 = lim->seg2_max;
            seg1 = ntq - 1u - seg2;
        }
        if (seg1 > lim->seg1_max) {
            seg1 = lim->seg1_max;
            seg2 = ntq - 1u - seg1;
        }
        if (seg1 < 1u || seg2 < 1u || seg2 > lim->seg2_max)
            continue;
        uint32_t sp = (1u + seg1) * 1000u / ntq; /* a clamped segment may miss the target: next brp */
        if (sp + 25u < sp_permille || sp > sp_permille + 25u)
            continue;
        out->brp = (uint16_t)brp;
        out->seg1 = (uint16_t)seg1;
        out->seg2 = (uint8_t)seg2;
        out->sjw = (uint8_t)(seg2 < lim->sjw_max ? seg2 : lim->sjw_max);
        return true;
    }
    return false;
}
