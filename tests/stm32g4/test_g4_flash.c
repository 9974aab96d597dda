/* test_g4_flash.c: the flash driver's register programming and its window on
 * a fake register space (built twice: -DAD_CHIP_G431 and -DAD_CHIP_G474).
 * Checked: unlock keys, page number and bank bit for an erase, the double
 * word written at the address, and that every operation outside the window
 * (or misaligned) is refused before any register or memory is touched. */
#include <string.h>

#include "ad_test.h"
#include "fake_regs.h"
#include "g4_flash.h"
#include "stm32g4_regs.h"

#define FLASH_MEM(a) AD_REG((a), 0u)

static void test_refusals_touch_nothing(void)
{
    fake_regs_clear();
    g4_flash_refused = 0u;
    g4_flash_set_window(0x08002000u, 0x08004000u);
    FLASH_CR = AD_MSK(FLASH_CR_LOCK);
    uint8_t b[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    AD_CHECK_EQ_INT(g4_flash_erase_page(0x08001800u), -1);  /* bootloader page */
    AD_CHECK_EQ_INT(g4_flash_erase_page(0x08004000u), -1);  /* just past the window */
    AD_CHECK_EQ_INT(g4_flash_erase_page(0x08002004u), -1);  /* not a page start */
    AD_CHECK_EQ_INT(g4_flash_program_dword(0x08001FF8u, b), -1);
    AD_CHECK_EQ_INT(g4_flash_program_dword(0x08004000u, b), -1);
    AD_CHECK_EQ_INT(g4_flash_program_dword(0x08002004u, b), -1); /* misaligned */
    AD_CHECK_EQ_INT(g4_flash_refused, 6);
    AD_CHECK_EQ_INT(FLASH_CR, AD_MSK(FLASH_CR_LOCK)); /* untouched, still locked */
    AD_CHECK_EQ_INT(FLASH_KEYR, 0u);
    AD_CHECK_EQ_INT(FLASH_MEM(0x08001FF8u), 0xFFFFFFFFu);
    AD_CHECK_EQ_INT(FLASH_MEM(0x08004000u), 0xFFFFFFFFu);
    g4_flash_set_window(0u, 0u); /* closed: nothing allowed */
    AD_CHECK_EQ_INT(g4_flash_program_dword(0x08002000u, b), -1);
}

static void test_program_and_erase_registers(void)
{
    fake_regs_clear();
    FLASH_CR = AD_MSK(FLASH_CR_LOCK);
#if defined(AD_CHIP_G474)
    FLASH_OPTR = AD_MSK(FLASH_OPTR_DBANK); /* dual bank, 2 KiB pages (as shipped) */
    uint32_t page_addr = 0x0807F800u, pnb = 127u, bank = 1u;
#else
    uint32_t page_addr = 0x0801F800u, pnb = 63u, bank = 0u;
#endif
    AD_CHECK_EQ_INT(g4_flash_page_size(), 2048u);
    g4_flash_set_window(page_addr - 2048u, page_addr + 2048u);
    uint8_t b[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    AD_CHECK_EQ_INT(g4_flash_program_dword(page_addr + 8u, b), 0);
    AD_CHECK_EQ_INT(FLASH_MEM(page_addr + 8u), 0x04030201u);
    AD_CHECK_EQ_INT(FLASH_MEM(page_addr + 12u), 0x08070605u);
    AD_CHECK_EQ_INT(FLASH_KEYR, FLASH_KEY2);      /* unlocked with KEY1 then KEY2 */
    AD_CHECK((FLASH_CR & AD_MSK(FLASH_CR_PG)) == 0u); /* PG cleared again */
    AD_CHECK((FLASH_CR & AD_MSK(FLASH_CR_LOCK)) != 0u);
    AD_CHECK_EQ_INT(g4_flash_erase_page(page_addr), 0);
    AD_CHECK_EQ_INT(AD_GET(FLASH_CR_PNB, FLASH_CR), pnb);
#if defined(AD_CHIP_G474)
    AD_CHECK_EQ_INT(AD_GET(FLASH_CR_BKER, FLASH_CR), bank);
    /* single-bank option: 4 KiB pages, bank bit 0 */
    FLASH_OPTR = 0u;
    AD_CHECK_EQ_INT(g4_flash_page_size(), 4096u);
    g4_flash_set_window(0x0807F000u, 0x08080000u);
    AD_CHECK_EQ_INT(g4_flash_erase_page(0x0807F800u), -1); /* not a 4 KiB page start */
    AD_CHECK_EQ_INT(g4_flash_erase_page(0x0807F000u), 0);
    AD_CHECK_EQ_INT(AD_GET(FLASH_CR_PNB, FLASH_CR), 127u);
    AD_CHECK_EQ_INT(AD_GET(FLASH_CR_BKER, FLASH_CR), 0u);
#else
    (void)bank;
#endif
    AD_CHECK((FLASH_CR & AD_MSK(FLASH_CR_PER)) == 0u);
    AD_CHECK((FLASH_CR & AD_MSK(FLASH_CR_LOCK)) != 0u);
}

AD_TEST_MAIN(AD_RUN(test_refusals_touch_nothing); AD_RUN(test_program_and_erase_registers))
