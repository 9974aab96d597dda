/* fuzz_params.c: libFuzzer harness for the core's parameter service.
 *
 * Records of 8 bytes: op (Get, Set, Save, LoadDefaults, enable/disable
 * command), parameter id (biased onto the table), type, raw 32-bit value
 * (any bit pattern: NaN, infinities, denormals, out-of-range integers).
 * Invariants after each record: the result code is one of PsResult 0..7;
 * every stored value lies inside its [min, max] (floats never NaN); an
 * accepted Set reads back the raw value it wrote; a Set refused as OutOfRange,
 * WrongType, ReadOnly or UnknownId changes no value; the drive state is
 * defined. A storage failure (port flag) makes Save answer StorageError. */
#include <stdint.h>
#include <string.h>

#include "drv.h"
#include "fake_port.h"
#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n);
int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n)
{
    static drv_t drv;
    static struct ad_port_ctx port;
    static ad_pvalue_t before[AD_PARAM_COUNT];
    fuzz_fresh_drive(&drv, &port);
    for (size_t i = 0; i + 8 <= n; i += 8) {
        const uint8_t *r = in + i;
        uint16_t id = (uint16_t)(r[1] | (r[2] << 8));
        if (r[0] & 0x80u)
            id = ad_param_table[r[1] % AD_PARAM_COUNT].id;
        uint8_t type = r[3] & 7u;
        uint32_t raw = (uint32_t)r[4] | ((uint32_t)r[5] << 8) | ((uint32_t)r[6] << 16) | ((uint32_t)r[7] << 24);
        port.storage_fail = (r[3] & 0x80u) != 0u;
        memcpy(before, drv.values, sizeof before);
        uint8_t res = 0;
        uint32_t back = 0;
        switch (r[0] & 7u) {
        case 0:
            res = drv_param_get(&drv, id, &back);
            break;
        case 1:
        case 2:
        case 3:
            res = drv_param_set(&drv, id, type, raw);
            if (res == 0u) {
                FUZZ_REQUIRE(drv_param_get(&drv, id, &back) == 0u);
                FUZZ_REQUIRE(back == raw);
            } else if (res == 1u || res == 2u || res == 3u || res == 5u) {
                FUZZ_REQUIRE(memcmp(before, drv.values, sizeof before) == 0);
            }
            break;
        case 4:
            res = drv_param_save(&drv);
            if (port.storage_fail)
                FUZZ_REQUIRE(res != 0u);
            break;
        case 5:
            res = drv_param_load_defaults(&drv);
            break;
        default: {
            /* Command Enable / Disable through the frame path, then a tick */
            uint8_t cmd[8] = {(uint8_t)((r[0] & 8u) ? 1u : 2u), 0, 0, 0, 0, 0, 0, 0};
            (void)drv_rx_frame(&drv, (uint16_t)(0x0C0u | drv.node_id), cmd, 8, 0);
            drv_poll(&drv);
            port.t_us += 100u;
            drv_fast_isr(&drv);
            break;
        }
        }
        FUZZ_REQUIRE(res <= 7u);
        fuzz_check_drive(&drv, port.cur_A);
    }
    return 0;
}
