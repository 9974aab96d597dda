/* test_g4_param_store.c: the flash parameter store on a fake STM32G4 flash,
 * including power loss at every flash operation of a Save. */
#include <string.h>

#include "ad_test.h"
#include "g4_flash.h"
#include "g4_param_store.h"

#define AREA 0x0801F000u /* G4_PARAM_START of this test build (G431 layout) */

extern uint8_t fake_flash_mem[];
extern uint32_t fake_flash_ops, fake_flash_fail_after;
void fake_flash_reset(void);

static uint8_t img[AD_PORT_STORAGE_MAX_BYTES], back[AD_PORT_STORAGE_MAX_BYTES];

static void fill(uint8_t seed, size_t n)
{
    for (size_t i = 0; i < n; i++)
        img[i] = (uint8_t)(seed + i * 13u);
}

static void test_blank_and_roundtrip(void)
{
    fake_flash_reset();
    AD_CHECK_EQ_INT(g4_param_read(0, back, 4), -1); /* blank */
    fill(1, 300);
    AD_CHECK_EQ_INT(g4_param_write(img, 300), 0);
    AD_CHECK_EQ_INT(g4_param_read(0, back, 300), 0);
    AD_CHECK(memcmp(back, img, 300) == 0);
    AD_CHECK_EQ_INT(g4_param_read(100, back, 200), 0);
    AD_CHECK(memcmp(back, img + 100, 200) == 0);
    AD_CHECK_EQ_INT(g4_param_read(100, back, 201), -1); /* beyond the stored image */
    AD_CHECK_EQ_INT(g4_param_read(301, back, 0), -1);
    AD_CHECK_EQ_INT(g4_param_write(img, AD_PORT_STORAGE_MAX_BYTES + 1u), -1);
    AD_CHECK_EQ_INT(g4_flash_refused, 0);
    /* the window is closed again: nothing else may write the parameter area */
    uint8_t dw[8] = {0};
    AD_CHECK_EQ_INT(g4_flash_program_dword(AREA + 1024u, dw), -1);
    AD_CHECK_EQ_INT(g4_flash_erase_page(AREA), -1);
}

static void test_ping_pong(void)
{
    fake_flash_reset();
    for (uint8_t k = 0; k < 6; k++) {
        fill(k, 64u + k);
        AD_CHECK_EQ_INT(g4_param_write(img, 64u + k), 0);
        /* slots alternate: the newest record is in slot k % 2 */
        uint32_t magic;
        memcpy(&magic, fake_flash_mem + (AREA - 0x08000000u) + (k % 2u) * 2048u, 4);
        AD_CHECK_EQ_INT(magic, 0x53504441u);
        AD_CHECK_EQ_INT(g4_param_read(0, back, 64u + k), 0);
        AD_CHECK(memcmp(back, img, 64u + k) == 0);
    }
    /* a corrupted newest record: the older one is used */
    fake_flash_mem[(AREA - 0x08000000u) + 2048u + 16u + 3u] ^= 0x01u; /* slot 1 holds k = 5 */
    fill(4, 68);
    AD_CHECK_EQ_INT(g4_param_read(0, back, 68), 0);
    AD_CHECK(memcmp(back, img, 68) == 0);
}

/* Power lost after n flash operations of a Save: the previous image stays readable. */
static void test_power_loss_keeps_previous(void)
{
    unsigned checked = 0;
    for (uint32_t n = 1; n < 200u; n++) {
        fake_flash_reset();
        fill(7, 200);
        AD_CHECK_EQ_INT(g4_param_write(img, 200), 0);
        fill(9, 180);
        fake_flash_fail_after = fake_flash_ops + n;
        int rc = g4_param_write(img, 180);
        fake_flash_fail_after = 0u;
        if (rc == 0) {
            AD_CHECK_EQ_INT(n, 26u); /* erase + 23 data + 2 header double words */
            break;                   /* the whole Save fitted before the power loss */
        }
        AD_CHECK_EQ_INT(rc, -1);
        fill(7, 200);
        AD_CHECK_EQ_INT(g4_param_read(0, back, 200), 0);
        AD_CHECK(memcmp(back, img, 200) == 0);
        checked++;
    }
    AD_CHECK_EQ_INT(checked, 25u); /* a loss after each of the first 25 operations */
}

AD_TEST_MAIN(AD_RUN(test_blank_and_roundtrip); AD_RUN(test_ping_pong); AD_RUN(test_power_loss_keeps_previous))
