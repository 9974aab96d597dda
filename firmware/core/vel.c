/* vel.c: velocity estimators; equations and the reading of the thesis in vel.h. */
#include "vel.h"

#include <math.h>

#define VEL_TWO_PI_F 6.28318530718f

_Static_assert((VEL_ALT_LEN & (VEL_ALT_LEN - 1u)) == 0u && VEL_ALT_LEN >= 2u, "VEL_ALT_LEN must be a power of two");

uint32_t vel_n_opt(uint32_t counts_per_rev, float dt_s, float max_acc_rad_s2)
{
    if (counts_per_rev == 0u || !(dt_s > 0.0f) || !(max_acc_rad_s2 > 0.0f)) {
        return 1u;
    }
    /* eq. 5.49: floor(sqrt(2 pi / (P T_s^2 A_max)) + 1) */
    float x = VEL_TWO_PI_F / ((float)counts_per_rev * dt_s * dt_s * max_acc_rad_s2);
    float n = floorf(sqrtf(x) + 1.0f);
    if (n > 4.0e9f) {
        return 4000000000u;
    }
    return n < 1.0f ? 1u : (uint32_t)n;
}

int vel_configure(vel_config_t *cfg)
{
    if (cfg->counts_per_rev == 0u || !(cfg->dt_s > 0.0f) || (uint32_t)cfg->method > 3u) {
        return -1;
    }
    uint32_t n = cfg->window_samples;
    if ((cfg->method == VEL_METHOD_M || cfg->method == VEL_METHOD_MT) && (n < 1u || n > VEL_RING_LEN)) {
        return -1;
    }
    if (cfg->s_min_window < 1u) {
        cfg->s_min_window = 1u;
    }
    if (cfg->max_acc_rad_s2 > 0.0f) {
        cfg->n_opt = vel_n_opt(cfg->counts_per_rev, cfg->dt_s, cfg->max_acc_rad_s2);
    } else {
        if (cfg->n_opt_samples < 1u) {
            return -1;
        }
        cfg->n_opt = cfg->n_opt_samples;
    }
    uint32_t nc = cfg->n_opt > VEL_RING_LEN ? VEL_RING_LEN : cfg->n_opt;
    switch (cfg->method) {
    case VEL_METHOD_M:
        cfg->ring_n = n;
        break;
    case VEL_METHOD_MT:
        cfg->ring_n = n > nc ? n : nc;
        break;
    default:
        cfg->ring_n = nc;
        break;
    }
    cfg->unit_vel_rad_s = VEL_TWO_PI_F / ((float)cfg->counts_per_rev * cfg->dt_s);
    cfg->ring_scale = cfg->unit_vel_rad_s / (float)cfg->ring_n;
    return 0;
}

void vel_reset(vel_state_t *st)
{
    for (uint32_t k = 0u; k < VEL_RING_LEN; k++) {
        st->ring[k] = 0;
    }
    st->ring_head = 0u;
    st->ring_sum = 0;
    st->n = 0u;
    st->prev_me = 0;
    st->base = 0;
    st->sync_sum = 0;
    st->sync_len = 0u;
    st->last_sign = 0;
    st->undo_valid = false;
    st->undo_last_sign = 0;
    st->undo_vel_rad_s = 0.0f;
    st->undo_window = 0u;
    st->undo_upd_at = 0u;
    st->cum = 0u;
    for (uint32_t k = 0u; k < VEL_ALT_LEN; k++) {
        st->alt_n[k] = 0u;
        st->alt_c[k] = 0u;
    }
    st->alt_head = 0u;
    st->alt_tail = 0u;
    st->alt_len = 1u; /* the reset is the first window start */
    st->undo_n = 0u;
    st->undo_ring_pos = 0u;
    st->undo_dev = 0;
    st->vel_rad_s = 0.0f;
    st->window = 0u;
    st->upd_at = 0u;
    st->cancellations = 0u;
    st->compulsory = 0u;
}

float vel_age_samples(const vel_state_t *st)
{
    return 0.5f * (float)st->window + (float)(uint32_t)(st->n - st->upd_at);
}

/* Close the alteration window: estimate = its average. */
static void vel_measure_sync(const vel_config_t *cfg, vel_state_t *st)
{
    st->vel_rad_s = cfg->unit_vel_rad_s * (float)st->sync_sum / (float)st->sync_len;
    st->window = st->sync_len;
    st->upd_at = st->n;
    st->sync_sum = 0;
    st->sync_len = 0u;
}

bool vel_update(const vel_config_t *cfg, vel_state_t *st, int32_t me_counts)
{
    int32_t me = me_counts;
    if ((uint32_t)me + 32767u > 65534u) { /* outside -32767..32767: one test in the common case */
        me = me > 0 ? 32767 : -32767;
    }
    st->n++;
    /* ring window over the last ring_n samples (M method, compulsory measurement) */
    uint32_t head = st->ring_head;
    const uint32_t pos = head;
    st->ring_sum += me - st->ring[head];
    st->ring[head] = (int16_t)me;
    head++;
    st->ring_head = head >= cfg->ring_n ? 0u : head;

    if (cfg->method == VEL_METHOD_M) {
        st->vel_rad_s = cfg->ring_scale * (float)st->ring_sum;
        st->window = cfg->ring_n;
        st->upd_at = st->n;
        st->prev_me = me;
        return true;
    }

    bool updated = false;
    if (cfg->method != VEL_METHOD_S) {
        st->sync_sum += me;
        st->sync_len++;
    }

    if (cfg->method == VEL_METHOD_S) {
        st->cum += (uint32_t)me;
        /* window start: the newest stored alteration at least s_min_window
         * samples old (or the oldest stored). Alterations are stored at distinct
         * samples and the age threshold advances one sample per tick, so at most
         * one more alteration reaches it per tick: one step per tick keeps the
         * start exact without a loop (a cancellation only removes the newest). */
        const uint32_t mask = VEL_ALT_LEN - 1u;
        {
            uint32_t j = st->alt_tail;
            if (j != st->alt_head && (uint32_t)(st->n - st->alt_n[(j + 1u) & mask]) >= cfg->s_min_window) {
                st->alt_tail = (j + 1u) & mask;
            }
        }
        int32_t base = st->base;
        if (me != base) {
            if (me == st->prev_me) {
                /* the value repeats: it is the new offset, not an alteration */
                st->base = me;
                st->last_sign = 0;
                st->undo_valid = false;
            } else {
                int8_t sign = me > base ? (int8_t)1 : (int8_t)-1;
                if (cfg->cancel_alternate && st->undo_valid && st->last_sign != 0 && sign != st->last_sign) {
                    /* disordered pair (5.7.1): undo the previous alteration, its
                     * event leaves the list so the windows on both sides merge */
                    st->vel_rad_s = st->undo_vel_rad_s;
                    st->window = st->undo_window;
                    st->upd_at = st->undo_upd_at;
                    updated = true;
                    if (st->alt_tail == st->alt_head) {
                        /* the start had reached the removed alteration: the one
                         * before it is at least as old, so it is the start now */
                        st->alt_tail = (st->alt_head - 1u) & mask;
                    }
                    st->alt_head = (st->alt_head - 1u) & mask;
                    st->alt_len--;
                    st->last_sign = st->undo_last_sign;
                    st->undo_valid = false;
                    st->cancellations++;
                    /* take the pair out of the ring window */
                    int32_t dev = me - base;
                    st->ring[pos] = (int16_t)(st->ring[pos] - dev);
                    st->ring_sum -= dev;
                    if ((uint32_t)(st->n - st->undo_n) < cfg->ring_n) {
                        st->ring[st->undo_ring_pos] = (int16_t)(st->ring[st->undo_ring_pos] - st->undo_dev);
                        st->ring_sum -= st->undo_dev;
                    }
                } else {
                    st->undo_vel_rad_s = st->vel_rad_s;
                    st->undo_window = st->window;
                    st->undo_upd_at = st->upd_at;
                    st->undo_last_sign = st->last_sign;
                    st->undo_valid = true;
                    st->undo_n = st->n;
                    st->undo_ring_pos = pos;
                    st->undo_dev = me - base;
                    st->last_sign = sign;
                    /* window: from the start kept above to this alteration */
                    uint32_t j = st->alt_tail;
                    uint32_t w = st->n - st->alt_n[j];
                    st->vel_rad_s = cfg->unit_vel_rad_s * (float)(int32_t)(st->cum - st->alt_c[j]) / (float)w;
                    st->window = w;
                    st->upd_at = st->n;
                    updated = true;
                    uint32_t h = (st->alt_head + 1u) & mask;
                    if (st->alt_len < VEL_ALT_LEN) {
                        st->alt_len++;
                    } else if (h == st->alt_tail) {
                        st->alt_tail = (h + 1u) & mask; /* the oldest is overwritten */
                    }
                    st->alt_head = h;
                    st->alt_n[h] = st->n;
                    st->alt_c[h] = st->cum;
                }
            }
        }
    } else if (me != 0) {
        /* T: every sample with a count; M/T: the first one after n samples */
        if (cfg->method == VEL_METHOD_T || st->sync_len >= cfg->window_samples) {
            vel_measure_sync(cfg, st);
            updated = true;
        }
    }
    st->prev_me = me;

    if (!updated && (uint32_t)(st->n - st->upd_at) >= cfg->ring_n) {
        /* compulsory measurement (5.8.3): M method over the last n_c samples */
        st->vel_rad_s = cfg->ring_scale * (float)st->ring_sum;
        st->window = cfg->ring_n;
        st->upd_at = st->n;
        st->compulsory++;
        updated = true;
    }
    return updated;
}
