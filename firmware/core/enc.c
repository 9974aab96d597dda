/* enc.c: encoder counting; equations in enc.h. */
#include "enc.h"

#define ENC_TWO_PI_F 6.28318530718f

int enc_configure(enc_config_t *cfg)
{
    if (cfg->counts_per_rev < 4u || cfg->counts_per_rev > ENC_MAX_COUNTS_PER_REV || !(cfg->gear_ratio > 0.0f)) {
        return -1;
    }
    cfg->rad_per_count = ENC_TWO_PI_F / (float)cfg->counts_per_rev;
    cfg->joint_rad_per_count = cfg->rad_per_count / cfg->gear_ratio;
    return 0;
}

void enc_reset(enc_state_t *st, uint16_t hw16)
{
    st->pos_counts = 0;
    st->last_hw16 = hw16;
    st->quad_state = 0xFFu; /* unknown until the first sample */
    st->index_seen = false;
    st->index_pos_counts = 0;
    st->illegal_transitions = 0u;
    st->index_errors = 0u;
}

/* Transition table indexed by (previous state << 2) | new state, state = A<<1 | B.
 * Gray order 0 -> 1 -> 3 -> 2 -> 0 counts +1. 2 marks an illegal transition. */
static const int8_t enc_quad_table[16] = {
    /* prev 0 (00): to 00 01 10 11 */ 0, +1, -1, 2,
    /* prev 1 (01) */ -1, 0, 2, +1,
    /* prev 2 (10) */ +1, 2, 0, -1,
    /* prev 3 (11) */ 2, -1, +1, 0,
};

int32_t enc_quad_sample(enc_state_t *st, bool a, bool b)
{
    uint8_t s = (uint8_t)(((a ? 1u : 0u) << 1) | (b ? 1u : 0u));
    if (st->quad_state > 3u) { /* first sample: reference only */
        st->quad_state = s;
        return 0;
    }
    int8_t step = enc_quad_table[(st->quad_state << 2) | s];
    st->quad_state = s;
    if (step == 2) {
        st->illegal_transitions++;
        return 0;
    }
    st->pos_counts += step;
    return step;
}

/* x mod m for m <= 2^24 with 32-bit divisions only (no 64-bit division
 * routine in the image): one division while x < 2^32, else Horner over the
 * eight bytes of x (r < m <= 2^24, so (r << 8) | byte fits 32 bits). */
static uint32_t enc_mod_u64(uint64_t x, uint32_t m)
{
    if ((x >> 32) == 0u) {
        return (uint32_t)x % m;
    }
    uint32_t r = 0u;
    for (int sh = 56; sh >= 0; sh -= 8) {
        r = ((r << 8) | (uint32_t)((x >> sh) & 0xFFu)) % m;
    }
    return r;
}

bool enc_index(const enc_config_t *cfg, enc_state_t *st, uint16_t hw16_at_index)
{
    /* The latched value lies within half a counter range of the last read. */
    int32_t back = (int32_t)(int16_t)(uint16_t)(hw16_at_index - st->last_hw16);
    int64_t at = st->pos_counts + back;
    if (!st->index_seen) {
        st->index_seen = true;
        st->index_pos_counts = at;
        return true;
    }
    /* r = (at - reference) mod P, folded into (-P/2, P/2] */
    const uint32_t cpr = cfg->counts_per_rev;
    int64_t diff = at - st->index_pos_counts;
    uint64_t mag = diff < 0 ? 0u - (uint64_t)diff : (uint64_t)diff;
    uint32_t u = enc_mod_u64(mag, cpr);
    if (diff < 0 && u != 0u) {
        u = cpr - u;
    }
    uint32_t off = u > cpr / 2u ? cpr - u : u; /* |r| */
    if (off > cfg->index_tolerance_counts) {
        st->index_errors++;
        return false;
    }
    return true;
}

void enc_zero(enc_state_t *st)
{
    st->index_pos_counts -= st->pos_counts;
    st->pos_counts = 0;
}

float enc_pos_rad(const enc_config_t *cfg, const enc_state_t *st)
{
    /* Split to keep single precision meaningful far from zero: whole revolutions
     * and the remainder are converted separately. */
    int64_t cpr = (int64_t)cfg->counts_per_rev;
    int64_t rev = st->pos_counts / cpr;
    int64_t rem = st->pos_counts - rev * cpr;
    return (float)rev * ENC_TWO_PI_F + (float)rem * cfg->rad_per_count;
}

float enc_joint_pos_rad(const enc_config_t *cfg, const enc_state_t *st)
{
    return enc_pos_rad(cfg, st) / cfg->gear_ratio;
}
