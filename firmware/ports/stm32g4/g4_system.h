/* g4_system.h: clocks, GPIO, time base, reset and the bootloader mailbox,
 * shared by the STM32G4 application port and the bootloader. */
#ifndef G4_SYSTEM_H
#define G4_SYSTEM_H

#include <stdbool.h>
#include <stdint.h>

#include "stm32g4_regs.h"

/* Bootloader mailbox: 16 bytes at the start of RAM (linker region MAILBOX),
 * never initialised by either image, so it survives a software reset. */
typedef struct {
    uint32_t magic;   /* G4_MB_MAGIC */
    uint32_t request; /* G4_MB_* */
    uint32_t node_id; /* node id the application ran with (0..31) */
    uint32_t check;   /* ~(magic ^ request ^ node_id) */
} g4_mailbox_t;
#define G4_MB_MAGIC 0xAD0B1A0Du
#define G4_MB_STAY_IN_BOOTLOADER 0x53544159u /* set by EnterBootloader */
#define G4_MB_START_APP 0x474F4150u          /* set by the bootloader's Boot: skip its listen window */

extern volatile g4_mailbox_t g4_mailbox;
void g4_mailbox_write(uint32_t request, uint32_t node_id);
/* Returns the request (0 when the mailbox is not valid) and clears the mailbox. */
uint32_t g4_mailbox_take(uint32_t *node_id);

/* Clock tree of board.h: 170 MHz from HSE via the PLL, boost mode, 4 wait
 * states, caches and prefetch on. Returns true when running from HSE, false
 * after falling back to HSI16 (same 170 MHz). Each wait has a timeout. */
bool g4_clock_init(void);

typedef enum { G4_PIN_INPUT = 0, G4_PIN_OUTPUT = 1, G4_PIN_AF = 2, G4_PIN_ANALOG = 3 } g4_pin_mode_t;
/* Configures pin of port (GPIOA_BASE, ...): mode, alternate function (AF mode),
 * pull (0 none, 1 up, 2 down), very high speed for outputs. */
void g4_pin(uint32_t port, uint32_t pin, g4_pin_mode_t mode, uint32_t af, uint32_t pull);
void g4_pin_write(uint32_t port, uint32_t pin, bool high);

/* SysTick at 1 kHz; microsecond clock (wraps at 2^32 us) from the millisecond
 * count and the SysTick down-counter. */
void g4_time_init(void);
uint32_t g4_time_us(void);
void g4_delay_us(uint32_t us);

void g4_iwdg_start(uint32_t prescaler_code, uint32_t reload);
void g4_iwdg_kick(void);

/* Cycle counter (DWT CYCCNT, 170 per us). */
void g4_cycles_init(void);
uint32_t g4_cycles(void);

__attribute__((noreturn)) void g4_system_reset(void);

#endif
