/* g4_flash.c: see g4_flash.h. */
#include "g4_flash.h"

#include <string.h>

#include "stm32g4_regs.h"

#define G4_FLASH_BASE 0x08000000u
#define G4_FLASH_ERR_MASK                                                                               \
    (AD_MSK(FLASH_SR_OPERR) | AD_MSK(FLASH_SR_PROGERR) | AD_MSK(FLASH_SR_WRPERR) | AD_MSK(FLASH_SR_PGAERR) | \
     AD_MSK(FLASH_SR_SIZERR) | AD_MSK(FLASH_SR_PGSERR) | AD_MSK(FLASH_SR_MISERR) | AD_MSK(FLASH_SR_FASTERR) | \
     AD_MSK(FLASH_SR_RDERR) | AD_MSK(FLASH_SR_OPTVERR))

uint32_t g4_flash_refused, g4_flash_errors;
static uint32_t win_start, win_end;

void g4_flash_set_window(uint32_t start, uint32_t end)
{
    win_start = start;
    win_end = end;
}

static int dual_bank(void)
{
#if defined(AD_CHIP_G474)
    return AD_GET(FLASH_OPTR_DBANK, FLASH_OPTR) != 0u;
#else
    return 0;
#endif
}

uint32_t g4_flash_page_size(void)
{
#if defined(AD_CHIP_G474)
    return dual_bank() ? 2048u : 4096u;
#else
    return 2048u;
#endif
}

static int inside(uint32_t addr, uint32_t len)
{
    return addr >= win_start && addr <= win_end && len <= win_end - addr;
}

static int wait_idle(void)
{
    for (uint32_t i = 0; i < 20000000u; i++) { /* > 40 ms page erase at 170 MHz */
        if ((FLASH_SR & AD_MSK(FLASH_SR_BSY)) == 0u)
            return 0;
    }
    return -1;
}

static void unlock(void)
{
    if (FLASH_CR & AD_MSK(FLASH_CR_LOCK)) {
        FLASH_KEYR = FLASH_KEY1;
        FLASH_KEYR = FLASH_KEY2;
    }
}

static void lock(void)
{
    FLASH_CR |= AD_MSK(FLASH_CR_LOCK);
}

static int finish(void)
{
    int rc = wait_idle();
    uint32_t sr = FLASH_SR;
    if (sr & G4_FLASH_ERR_MASK)
        rc = -1;
    FLASH_SR = sr & (G4_FLASH_ERR_MASK | AD_MSK(FLASH_SR_EOP)); /* write 1 to clear */
    if (rc != 0)
        g4_flash_errors++;
    return rc;
}

/* The flash data cache is not updated by erase or program (RM0440 3.3.4):
 * drop its lines before anything reads the changed area (the verify below,
 * the image or parameter checks). */
static void dcache_flush(void)
{
    FLASH_ACR &= ~AD_MSK(FLASH_ACR_DCEN);
    FLASH_ACR |= AD_MSK(FLASH_ACR_DCRST);
    FLASH_ACR &= ~AD_MSK(FLASH_ACR_DCRST);
    FLASH_ACR |= AD_MSK(FLASH_ACR_DCEN);
}

int g4_flash_erase_page(uint32_t addr)
{
    uint32_t page = g4_flash_page_size();
    if ((addr - G4_FLASH_BASE) % page != 0u || !inside(addr, page)) {
        g4_flash_refused++;
        return -1;
    }
    uint32_t off = addr - G4_FLASH_BASE;
    uint32_t bank = 0u, pnb = off / page;
    if (dual_bank()) {
        bank = off >= 0x40000u ? 1u : 0u;
        pnb = (off & 0x3FFFFu) / page;
    }
    if (wait_idle() != 0)
        return -1;
    unlock();
    FLASH_SR = FLASH_SR & (G4_FLASH_ERR_MASK | AD_MSK(FLASH_SR_EOP)); /* rc_w1: clear what is set */
    uint32_t cr = (FLASH_CR & ~(AD_MSK(FLASH_CR_PNB) | AD_MSK(FLASH_CR_PG))) | AD_MSK(FLASH_CR_PER) |
                  AD_VAL(FLASH_CR_PNB, pnb);
#if defined(AD_CHIP_G474)
    cr = (cr & ~AD_MSK(FLASH_CR_BKER)) | AD_VAL(FLASH_CR_BKER, bank);
#else
    (void)bank;
#endif
    FLASH_CR = cr;
    FLASH_CR = cr | AD_MSK(FLASH_CR_STRT);
    int rc = finish();
    FLASH_CR &= ~AD_MSK(FLASH_CR_PER);
    lock();
    dcache_flush();
    return rc;
}

int g4_flash_program_dword(uint32_t addr, const uint8_t bytes[8])
{
    if ((addr & 7u) != 0u || !inside(addr, 8u)) {
        g4_flash_refused++;
        return -1;
    }
    uint32_t w[2];
    memcpy(w, bytes, 8);
    if (wait_idle() != 0)
        return -1;
    unlock();
    FLASH_SR = FLASH_SR & (G4_FLASH_ERR_MASK | AD_MSK(FLASH_SR_EOP)); /* rc_w1: clear what is set */
    FLASH_CR = (FLASH_CR & ~AD_MSK(FLASH_CR_PER)) | AD_MSK(FLASH_CR_PG);
    AD_REG(addr, 0u) = w[0];
    AD_REG(addr, 4u) = w[1];
    int rc = finish();
    FLASH_CR &= ~AD_MSK(FLASH_CR_PG);
    lock();
    dcache_flush();
    if (rc == 0 && (AD_REG(addr, 0u) != w[0] || AD_REG(addr, 4u) != w[1])) {
        g4_flash_errors++;
        rc = -1; /* read-back verify */
    }
    return rc;
}

void g4_flash_read(uint32_t addr, void *buf, uint32_t len)
{
    uint8_t *out = buf;
    for (uint32_t i = 0; i < len; i++) {
        uint32_t a = addr + i;
        out[i] = (uint8_t)(AD_REG(a & ~3u, 0u) >> (8u * (a & 3u)));
    }
}
