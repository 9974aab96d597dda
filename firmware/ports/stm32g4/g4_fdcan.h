/* g4_fdcan.h: FDCAN1 driver (classic CAN and CAN FD), polled from the main loop.
 *
 * Kernel clock PCLK1 = 170 MHz, no divider. Bit timing from g4_can_timing()
 * (1 Mbit/s nominal with 1, 2 or 5 Mbit/s data phase). Rx FIFO 0 (3 elements,
 * blocking: a frame arriving while it is full is lost and counted), Tx queue
 * (3 elements, the lowest id pending is sent first). Acceptance: up to 8 standard-id ranges, everything else,
 * extended and remote frames are rejected in hardware. Bus-off: the
 * controller stops (CCCR.INIT set by hardware); g4_fdcan_poll() counts it and,
 * after holdoff_us, clears INIT so the controller rejoins after 128 x 11
 * recessive bits (ISO 11898-1 recovery). */
#ifndef G4_FDCAN_H
#define G4_FDCAN_H

#include <stdbool.h>
#include <stdint.h>

#include "g4_can_timing.h"

#define G4_CAN_FD 0x01u  /* same values as AD_PORT_CAN_FD / _BRS */
#define G4_CAN_BRS 0x02u
#define G4_CAN_MAX_RANGES 8u

typedef struct {
    uint32_t nominal_bps;   /* 1000000 */
    uint32_t data_bps;      /* 5000000 (FD with bit-rate switch); = nominal: no BRS */
    bool fd;                /* accept and send FD frames */
    uint8_t n_ranges;
    uint16_t range_lo[G4_CAN_MAX_RANGES], range_hi[G4_CAN_MAX_RANGES]; /* accepted 11-bit ids, inclusive */
    uint32_t holdoff_us;    /* wait after bus-off before recovery */
} g4_fdcan_config_t;

typedef struct {
    uint32_t rx, tx, tx_full, rx_lost, bus_off_events, recoveries;
    uint8_t tec, rec, lec, dlec;  /* last read of ECR / PSR */
    bool bus_off, error_passive, warning;
    g4_bit_timing_t nom, data;
} g4_fdcan_stats_t;

/* Returns 0, or -1 when the bit rates have no exact timing at 170 MHz. */
int g4_fdcan_init(const g4_fdcan_config_t *cfg);
/* Queues one frame (len 0..8 classic, FD lengths with G4_CAN_FD; other
 * lengths are padded with zeros up to the next valid FD length). 0 or -1 (full / bad). */
int g4_fdcan_tx(uint16_t id, const uint8_t *data, uint8_t len, uint8_t flags);
/* Takes one received frame: returns true and fills id, data (64 bytes), len, flags. */
bool g4_fdcan_rx(uint16_t *id, uint8_t *data, uint8_t *len, uint8_t *flags);
/* Main loop: error counters, bus-off detection and recovery. */
void g4_fdcan_poll(uint32_t now_us);
bool g4_fdcan_tx_idle(void);
const g4_fdcan_stats_t *g4_fdcan_stats(void);

/* FD length <-> DLC (ISO 11898-1: 0..8, 12, 16, 20, 24, 32, 48, 64). */
uint8_t g4_can_len_to_dlc(uint8_t len);
uint8_t g4_can_dlc_to_len(uint8_t dlc);

#endif
