/* sim_plant.c: the simulator's per-step plant work for all joints in one call
 * (build/libacceldrive_sim.so, loaded by hil_sim/py/plant.py through cffi ABI mode).
 *
 * One simp_tick() = one physics step (one fast tick of every drive):
 *   1. encoder model (hil_sim/py/encoder.py, same equations):
 *        theta_m   = gear * q
 *        theta_s   = theta_m + scale_err sin(scale_harm theta_m + scale_phase)
 *                            + micro_amp sin(micro_w t + micro_phase)
 *        counts    = floor(theta_s * counts_per_rad) + offset     (ideal: floor(q * counts_per_rad * gear))
 *        stuck joints keep their last output
 *      (skipped when the caller filled counts itself: the missing-count model's
 *      random draws stay in numpy, encoder.py);
 *   2. the firmware core: adh_step(counts, cur_ref) through the function pointer
 *      given at bind time (the very symbol of build/libacceldrive_host.so);
 *   3. amplifier/motor/gear model (hil_sim/py/motor.py, same equations):
 *        cmd = cur_ref + i_dist, held for update_steps steps (multirate)
 *        i   = clip(cmd, -i_max, i_max)
 *        kt  = kt0 (1 + ripple sin(ripple_periods gear q))
 *        tau_m = kt i + tau_dist; 0 when broken
 *        tau_j = gear (tau_m - coulomb tanh(gear qd / omega_stick) - viscous gear qd)
 * Double precision (this is the plant, not the firmware); no state outside the
 * bound buffers, no allocation: repeated runs give the same bits.
 * Returns the number of frames waiting in the drives' tx queue (adh_tx_pending),
 * so the caller pops frames only on steps that have some; negative = adh_step error.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "sim_bus.h"

void simp_encoder(simp_plant_t *pl, double t_s)
{
    const uint32_t n = pl->n;
    if (pl->enc_mode == 0u) {
        for (uint32_t k = 0; k < n; ++k) {
            const int64_t out = (int64_t)floor(pl->pos_rad[k] * pl->enc_counts_per_rad_gear[k]);
            pl->enc_last_out[k] = out; /* a stuck fault freezes this value */
            pl->counts[k] = (int32_t)(uint32_t)(uint64_t)out;
        }
        return;
    }
    for (uint32_t k = 0; k < n; ++k) {
        double theta = pl->enc_gear[k] * pl->pos_rad[k];
        double raw_f;
        theta = theta + pl->enc_scale_err[k] * sin(pl->enc_scale_harm[k] * theta + pl->enc_scale_phase[k]);
        theta = theta + pl->enc_micro_amp[k] * sin(pl->enc_micro_w[k] * t_s + pl->enc_micro_phase[k]);
        raw_f = floor(theta * pl->enc_counts_per_rad[k]);
        int64_t out = (int64_t)raw_f + pl->enc_offset[k];
        if (pl->enc_stuck[k]) {
            out = pl->enc_last_out[k];
        }
        pl->enc_last_out[k] = out;
        pl->counts[k] = (int32_t)(uint32_t)(uint64_t)out; /* wraps like a hardware counter */
    }
}

void simp_motor(simp_plant_t *pl)
{
    const uint32_t n = pl->n;
    const uint64_t step = pl->motor_step++;
    for (uint32_t k = 0; k < n; ++k) {
        double cmd = (double)pl->cur_ref_A[k] + pl->i_dist_A[k];
        if (pl->multirate) {
            if (step % (uint64_t)pl->update_steps[k] == 0u) {
                pl->held_A[k] = cmd;
            }
            cmd = pl->held_A[k];
        }
        double i = fmin(fmax(cmd, -pl->i_max[k]), pl->i_max[k]);
        double tau_m;
        if (pl->any_ripple) {
            tau_m = pl->kt[k] * (1.0 + pl->ripple[k] * sin(pl->ripple_periods[k] * pl->gear[k] * pl->pos_rad[k])) * i;
        } else {
            tau_m = pl->kt[k] * i;
        }
        tau_m += pl->tau_dist_Nm[k];
        if (pl->broken[k]) {
            tau_m = 0.0;
        }
        const double omega_m = pl->gear[k] * pl->vel_rad_s[k];
        pl->i_A[k] = i;
        pl->tau_motor_Nm[k] = tau_m;
        pl->tau_joint_Nm[k] = pl->gear[k] * (tau_m - pl->coulomb[k] * tanh(omega_m * pl->inv_stick[k])
                                             - pl->viscous[k] * omega_m);
    }
}

int simp_tick(simp_plant_t *pl, double t_s)
{
    if (pl->enc_mode != 2u) {
        simp_encoder(pl, t_s);
    }
    int r = pl->adh_step(pl->counts, pl->cur_ref_A, pl->n);
    if (r != 0) {
        return r < 0 ? r : -r;
    }
    simp_motor(pl);
    return (int)pl->adh_tx_pending();
}

/* Dynamic bit stuffing over n bytes, MSB first (hil_sim/py/canbits.py _stuff_bytes, same rule: a stuff
 * bit of opposite level follows every run of five equal bits and starts the next run).
 * state_code = level * 5 + run (run 0..4). Returns the stuff bits inserted; *state_out the state after
 * the last bit, *last_out 1 when a stuff bit followed the last bit. */
int simp_stuff_bytes(int state_code, const char *data, uint32_t n, int *state_out, int *last_out)
{
    int level = state_code / 5;
    int run = state_code % 5;
    int inserted = 0;
    int last = 0;
    for (uint32_t i = 0; i < n; ++i) {
        const unsigned v = (unsigned char)data[i];
        for (int b = 7; b >= 0; --b) {
            const int bit = (int)((v >> b) & 1u);
            if (bit == level) {
                ++run;
            } else {
                level = bit;
                run = 1;
            }
            last = run == 5;
            if (last) {
                ++inserted;
                level = 1 - level;
                run = 1;
            }
        }
    }
    *state_out = level * 5 + run;
    *last_out = last;
    return inserted;
}
