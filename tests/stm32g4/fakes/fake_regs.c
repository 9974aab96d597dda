/* fake_regs.c: see fake_regs.h. */
#include "fake_regs.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PERIPH_LO 0x40000000u
#define PERIPH_HI 0x40030000u
#define FLASH_LO 0x08000000u
#define FLASH_HI 0x08080000u

static uint32_t periph[(PERIPH_HI - PERIPH_LO) / 4u];
static uint32_t flash[(FLASH_HI - FLASH_LO) / 4u];

volatile uint32_t *fake_reg(uintptr_t addr)
{
    if ((addr & 3u) != 0u) {
        fprintf(stderr, "fake_regs: unaligned access 0x%08lx\n", (unsigned long)addr);
        abort();
    }
    if (addr >= PERIPH_LO && addr < PERIPH_HI)
        return &periph[(addr - PERIPH_LO) / 4u];
    if (addr >= FLASH_LO && addr < FLASH_HI)
        return &flash[(addr - FLASH_LO) / 4u];
    fprintf(stderr, "fake_regs: access outside the modelled space: 0x%08lx\n", (unsigned long)addr);
    abort();
}

void fake_regs_clear(void)
{
    memset(periph, 0, sizeof periph);
    memset(flash, 0xFF, sizeof flash);
}
