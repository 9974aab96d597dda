/* enc.h: encoder counting (prefix enc_).
 *
 * Equations:
 *   counter extension   delta(i) = (int16)(c16(i) - c16(i-1))   (two's complement wrap)
 *                       pos(i)   = pos(i-1) + delta(i)          (int64 wide count)
 *     exact while the shaft moves fewer than 32768 counts between two reads,
 *     in either direction (the hardware counter's half range).
 *   x4 quadrature       state s = (A << 1) | B, Gray sequence 00 -> 01 -> 11 -> 10 -> 00
 *                       is +1 per edge, the reverse order -1; a change of both lines
 *                       between two samples is an illegal transition: it is counted
 *                       and adds nothing (direction unknown), so the decoder never
 *                       invents motion; the next legal edge resynchronises.
 *   index               the wide count latched at each index edge; the first index
 *                       fixes the reference, later ones must land on it modulo
 *                       counts_per_rev (+- index_tolerance_counts) or are counted as
 *                       index errors (lost counts or electrical noise).
 *   angle               pos_rad   = pos * 2 pi / counts_per_rev           (motor side)
 *                       joint_rad = pos_rad / gear_ratio
 * counts_per_rev counts x4 edges (4 x pulses per revolution of the disc).
 */
#ifndef AD_ENC_H
#define AD_ENC_H

#include <stdbool.h>
#include <stdint.h>

#define ENC_MAX_COUNTS_PER_REV 16777216u /* 2^24 (params.toml max): the index check's 32-bit modulo */

typedef struct {
    uint32_t counts_per_rev;         /* x4 counts per motor revolution, 4..ENC_MAX_COUNTS_PER_REV */
    float gear_ratio;                /* motor revolutions per joint revolution, > 0 */
    uint32_t index_tolerance_counts; /* accepted index drift, counts (noise margin) */
    /* derived by enc_configure */
    float rad_per_count;             /* 2 pi / counts_per_rev */
    float joint_rad_per_count;       /* rad_per_count / gear_ratio */
} enc_config_t;

typedef struct {
    int64_t pos_counts;      /* wide count since reset */
    uint16_t last_hw16;      /* previous hardware counter value */
    uint8_t quad_state;      /* previous A/B state (software decoder) */
    bool index_seen;         /* a first index pulse has been latched */
    int64_t index_pos_counts;/* wide count at the first index edge */
    uint32_t illegal_transitions; /* software decoder: both lines changed in one sample */
    uint32_t index_errors;   /* index edges off the expected position */
} enc_state_t;

/* Returns 0, or -1 when counts_per_rev is outside 4..ENC_MAX_COUNTS_PER_REV or gear_ratio <= 0. */
int enc_configure(enc_config_t *cfg);
/* Start counting from hardware counter value hw16 at wide count 0. */
void enc_reset(enc_state_t *st, uint16_t hw16);
/* Fast tick: new hardware counter value; returns counts moved since the last call. */
static inline int32_t enc_update_hw16(enc_state_t *st, uint16_t hw16)
{
    int32_t delta = (int32_t)(int16_t)(uint16_t)(hw16 - st->last_hw16);
    st->last_hw16 = hw16;
    st->pos_counts += delta;
    return delta;
}
/* Software x4 decoder: one sample of the A and B lines; returns -1, 0 or +1. */
int32_t enc_quad_sample(enc_state_t *st, bool a, bool b);
/* Index edge seen with the hardware counter latched at hw16_at_index (the current
 * extension is used to place it). Returns true when it is consistent. */
bool enc_index(const enc_config_t *cfg, enc_state_t *st, uint16_t hw16_at_index);
/* Set the current position to zero counts (ZeroPosition command); keeps the index
 * reference consistent. */
void enc_zero(enc_state_t *st);
float enc_pos_rad(const enc_config_t *cfg, const enc_state_t *st);
float enc_joint_pos_rad(const enc_config_t *cfg, const enc_state_t *st);

#endif
