/* g4_can_timing.h: FDCAN bit timing from the kernel clock (pure integer code,
 * unit-tested on the host: tests/stm32g4/test_g4_can_timing.c).
 *
 * Bit time = brp * (1 + seg1 + seg2) kernel clocks (seg1 = propagation +
 * phase 1 segment), sample point = (1 + seg1) / (1 + seg1 + seg2). Search:
 * the smallest prescaler whose time-quantum count per bit is an integer that
 * fits the register fields and lets the sample point come within 2.5 % of
 * the target (nearest the target),
 * sjw = seg2 (largest resynchronisation jump the phase-2 segment allows).
 * At 170 MHz this gives (nominal: NBRP 1..512, NTSEG1 1..256, NTSEG2 1..128;
 * data: DBRP 1..32, DTSEG1 1..32, DTSEG2 1..16):
 *   1 Mbit/s nominal: brp 1, 170 tq = 1 + 135 + 34, sample point 80.0 %, sjw 34
 *   500 kbit/s:       brp 2, 170 tq, 80.0 %
 *   5 Mbit/s data:    brp 1, 34 tq = 1 + 26 + 7, sample point 79.4 %, sjw 7
 *   2 Mbit/s data:    brp 5, 17 tq = 1 + 13 + 3, 82.4 %
 *   1 Mbit/s data:    brp 5, 34 tq = 1 + 26 + 7, 79.4 %
 * Transmitter delay compensation (data phase >= 2 Mbit/s): offset = brp * seg1
 * kernel clocks (the secondary sample point at the data sample point), filter off. */
#ifndef G4_CAN_TIMING_H
#define G4_CAN_TIMING_H

#include <stdbool.h>
#include <stdint.h>

typedef struct {
    uint16_t brp;  /* prescaler, 1.. */
    uint16_t seg1; /* time quanta before the sample point (after sync) */
    uint8_t seg2;  /* time quanta after the sample point */
    uint8_t sjw;   /* resynchronisation jump width */
} g4_bit_timing_t;

typedef struct {
    uint16_t brp_max, seg1_max;
    uint8_t seg2_max, sjw_max;
} g4_bit_limits_t;

extern const g4_bit_limits_t g4_can_nominal_limits, g4_can_data_limits;

/* Returns false when no exact timing exists (bit rate not a divisor pattern of
 * clk_hz, or below 8 tq per bit). sp_permille: target sample point, e.g. 800. */
bool g4_can_timing(uint32_t clk_hz, uint32_t bit_rate, uint32_t sp_permille, const g4_bit_limits_t *lim,
                   g4_bit_timing_t *out);

#endif
