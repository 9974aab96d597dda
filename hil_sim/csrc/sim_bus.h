/* sim_bus.h: declarations of sim_plant.c and sim_bus.c (build/libacceldrive_sim.so); hil_sim/py/plant.py
 * feeds the block between the markers to cffi. */
#ifndef SIM_BUS_H
#define SIM_BUS_H
#include <stdint.h>

/* cffi-begin */
#define SIMB_MAX_NODES 66
#define SIMB_QCAP 64
#define SIMB_REC_CAP 4096

typedef int (*simp_step_fn)(const int32_t *enc_counts, float *cur_ref_A_out, uint32_t n);
typedef uint32_t (*simp_pending_fn)(void);
typedef int (*simb_rx_all_fn)(uint16_t id, const uint8_t *data, uint8_t len, uint8_t flags);
typedef int (*simb_tx_pop_fn)(uint32_t *drive, uint16_t *id, uint8_t *data, uint8_t *len, uint8_t *flags);

typedef struct {
    uint32_t n;
    uint32_t enc_mode; /* 0 ideal, 1 full model (scale, micro, offset, stuck), 2 counts given by caller */
    simp_step_fn adh_step;
    simp_pending_fn adh_tx_pending;
    const double *pos_rad;
    const double *vel_rad_s;
    const double *enc_gear;
    const double *enc_counts_per_rad;
    const double *enc_counts_per_rad_gear;
    const double *enc_scale_err;
    const double *enc_scale_harm;
    const double *enc_scale_phase;
    const double *enc_micro_amp;
    const double *enc_micro_w;
    const double *enc_micro_phase;
    const int64_t *enc_offset;
    const uint8_t *enc_stuck;
    int64_t *enc_last_out;
    int32_t *counts;
    float *cur_ref_A;
    const double *kt;
    const double *ripple;
    const double *ripple_periods;
    const double *i_max;
    const double *gear;
    const double *coulomb;
    const double *viscous;
    const double *inv_stick;
    const int64_t *update_steps;
    const double *i_dist_A;
    const double *tau_dist_Nm;
    const uint8_t *broken;
    double *held_A;
    double *i_A;
    double *tau_motor_Nm;
    double *tau_joint_Nm;
    uint64_t motor_step;
    uint32_t any_ripple;
    uint32_t multirate;
} simp_plant_t;

typedef struct {
    int64_t submit_ns;
    uint16_t id;
    uint8_t len;
    uint8_t flags; /* bit0 FD, bit1 BRS */
    uint8_t data[64];
} simb_frame_t;

typedef struct {
    int64_t t_ns;      /* end of transmission = delivery */
    int64_t submit_ns;
    int64_t start_ns;
    int64_t window_ns; /* end of the step in which it was delivered */
    int32_t src;       /* node index */
    uint16_t id;
    uint8_t len;
    uint8_t flags;
    uint8_t data[64];
} simb_rec_t;

typedef struct {
    uint32_t n_nodes;
    uint32_t n_drives;  /* nodes 0..n_drives-1 are the drives */
    uint32_t host_node;
    uint32_t qcap;      /* tx_queue_frames, <= SIMB_QCAP */
    uint32_t fd;
    int64_t nominal_ns;
    int64_t data_ns;
    simb_rx_all_fn adh_rx_all;
    simb_tx_pop_fn adh_tx_pop;
    int64_t busy_until_ns;
    uint32_t queued;
    uint32_t has_flight;
    simb_rec_t flight;
    uint8_t fifo[SIMB_MAX_NODES]; /* 1: the node sends in submission order (the host adapter); 0: its
                                   * lowest id first (FDCAN Tx queue mode, the drives' and boards') */
    uint32_t q_head[SIMB_MAX_NODES];
    uint32_t q_len[SIMB_MAX_NODES];
    simb_frame_t q[SIMB_MAX_NODES][SIMB_QCAP];
    uint32_t rec_len;
    uint32_t rec_window_from;
    uint32_t rec_overflow;
    simb_rec_t rec[SIMB_REC_CAP];
    uint64_t frames;
    uint64_t busy_ns;
    uint64_t dropped_tx_full;
    uint32_t max_queue;
    uint32_t drive_rejects;
    uint32_t sync_delivered;
    uint32_t fb_seen;
    uint8_t fb_mask[SIMB_MAX_NODES];
    /* sensor boards (nodes sens_first .. sens_first + sens_n - 1): their SensForce/SensImu frames count
     * as feedback to the Sync like the drives' */
    uint32_t sens_first;
    uint32_t sens_n;
    uint32_t syncs;         /* Sync frames from the host delivered so far */
    uint8_t sync_len;       /* payload of the last one (the sensor boards echo its counter) */
    uint8_t sync_data[8];
} simb_bus_t;

int simp_tick(simp_plant_t *pl, double t_s);
void simp_motor(simp_plant_t *pl);
void simp_encoder(simp_plant_t *pl, double t_s);
int simp_stuff_bytes(int state_code, const char *data, uint32_t n, int *state_out, int *last_out);
int64_t simb_duration_ns(const simb_bus_t *b, uint16_t id, const uint8_t *data, uint32_t len, uint32_t fd,
                         uint32_t brs);
int simb_submit(simb_bus_t *b, uint32_t node, uint16_t id, const uint8_t *data, uint32_t len, uint32_t flags,
                int64_t t_ns);
int simb_advance(simb_bus_t *b, int64_t t_end_ns);
int simb_tick(simp_plant_t *pl, simb_bus_t *b, double t_s, int64_t t_ns, int64_t t_next_ns);
void simb_drained(simb_bus_t *b);
/* cffi-end */
#endif
