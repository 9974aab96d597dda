/* fake_g4_flash.c: g4_flash.h on a RAM model of the STM32G4 flash for host
 * tests of the parameter store: 2 KiB pages erased to 0xFF, programming only
 * erased double words, the window rule of the real driver, and power loss:
 * after fake_flash_fail_after more successful operations every erase and
 * program fails (the board lost power; nothing more reaches the flash). */
#include <string.h>

#include "g4_flash.h"

#define FF_BASE 0x08000000u
#define FF_SIZE (512u * 1024u)

uint8_t fake_flash_mem[FF_SIZE];
uint32_t fake_flash_ops, fake_flash_fail_after; /* 0: never fail */
uint32_t g4_flash_refused, g4_flash_errors;
static uint32_t win_lo, win_hi;

void fake_flash_reset(void);
void fake_flash_reset(void)
{
    memset(fake_flash_mem, 0xFF, sizeof fake_flash_mem);
    fake_flash_ops = 0u;
    fake_flash_fail_after = 0u;
    g4_flash_refused = g4_flash_errors = 0u;
    win_lo = win_hi = 0u;
}

void g4_flash_set_window(uint32_t start, uint32_t end)
{
    win_lo = start;
    win_hi = end;
}

uint32_t g4_flash_page_size(void)
{
    return 2048u;
}

static int power_lost(void)
{
    if (fake_flash_fail_after != 0u && fake_flash_ops >= fake_flash_fail_after)
        return 1;
    fake_flash_ops++;
    return 0;
}

int g4_flash_erase_page(uint32_t addr)
{
    if ((addr - FF_BASE) % 2048u != 0u || addr < win_lo || addr + 2048u > win_hi) {
        g4_flash_refused++;
        return -1;
    }
    if (power_lost())
        return -1;
    memset(fake_flash_mem + (addr - FF_BASE), 0xFF, 2048u);
    return 0;
}

int g4_flash_program_dword(uint32_t addr, const uint8_t bytes[8])
{
    if ((addr & 7u) != 0u || addr < win_lo || addr + 8u > win_hi) {
        g4_flash_refused++;
        return -1;
    }
    uint8_t *p = fake_flash_mem + (addr - FF_BASE);
    for (int i = 0; i < 8; i++) {
        if (p[i] != 0xFFu) {
            g4_flash_errors++;
            return -1;
        }
    }
    if (power_lost())
        return -1;
    memcpy(p, bytes, 8);
    return 0;
}

void g4_flash_read(uint32_t addr, void *buf, uint32_t len)
{
    memcpy(buf, fake_flash_mem + (addr - FF_BASE), len);
}
