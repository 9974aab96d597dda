/* fuzz_bl.c: libFuzzer harness for the bootloader's command handler.
 *
 * Records: base selector + length byte + payload, delivered to
 * bl_handle_frame on a fake 16 KiB flash. The fake flash aborts on any erase
 * or program outside the application area, on a misaligned operation, and on
 * programming a double word that is not erased (which the STM32G4 refuses).
 * Also checked: the answer's refused counter advances exactly on refusals,
 * the state is one of Idle/Erased/Writing/Verified, Boot is only accepted
 * for an image that passes the check. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bl_core.h"

#define APP_BASE 0x08002000u
#define PAGE 2048u
#define AREA (8u * PAGE)

#define REQUIRE(c)                                                            \
    do {                                                                      \
        if (!(c)) {                                                           \
            fprintf(stderr, "invariant failed: %s (%s:%d)\n", #c, __FILE__, __LINE__); \
            abort();                                                          \
        }                                                                     \
    } while (0)

static uint8_t mem[AREA];

static int f_erase(void *ctx, uint32_t a)
{
    (void)ctx;
    REQUIRE(a >= APP_BASE && a < APP_BASE + AREA && (a - APP_BASE) % PAGE == 0u);
    memset(mem + (a - APP_BASE), 0xFF, PAGE);
    return 0;
}

static int f_prog(void *ctx, uint32_t a, const uint8_t b[8])
{
    (void)ctx;
    REQUIRE(a >= APP_BASE && a + 8u <= APP_BASE + AREA && (a & 7u) == 0u);
    for (int k = 0; k < 8; k++)
        REQUIRE(mem[a - APP_BASE + (uint32_t)k] == 0xFFu);
    memcpy(mem + (a - APP_BASE), b, 8);
    return 0;
}

static const bl_flash_ops_t ops = {f_erase, f_prog};

int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n);
int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n)
{
    static bl_t bl;
    memset(mem, 0xFF, sizeof mem);
    bl_config_t cfg = {APP_BASE, AREA, PAGE, mem, 0x20000000u, 0x8000u, 1u, 3u};
    bl_init(&bl, &cfg, &ops, NULL);
    size_t i = 0;
    uint8_t d[64];
    while (i + 2 <= n) {
        uint16_t base = (uint16_t)(0x380u + 0x20u * (in[i] & 3u));
        uint16_t node = (in[i] & 4u) ? (uint16_t)((in[i] >> 3) & 0x1Fu) : cfg.node_id;
        uint8_t len = (uint8_t)(in[i + 1] % 66u);
        i += 2;
        size_t k = n - i < len ? n - i : len;
        memset(d, 0, sizeof d);
        memcpy(d, in + i, k > 64 ? 64 : k);
        i += k;
        uint32_t refused = bl.refused_total;
        uint8_t resp[8];
        bool answered = bl_handle_frame(&bl, (uint16_t)(base | node), d, len, resp);
        REQUIRE(answered == (node == cfg.node_id && base != 0x3A0u));
        if (answered) {
            REQUIRE((resp[1] != 0u) == (bl.refused_total == refused + 1u));
            REQUIRE(resp[3] == (uint8_t)bl.refused_total);
        } else {
            REQUIRE(bl.refused_total == refused);
        }
        REQUIRE(bl.state <= BL_STATE_VERIFIED);
        REQUIRE(bl.programmed <= bl.erased_bytes && bl.erased_bytes <= AREA);
        if (bl.boot_requested) {
            uint32_t crc;
            REQUIRE(bl_image_check(&cfg, mem, &crc));
            bl.boot_requested = false;
        }
    }
    return 0;
}
