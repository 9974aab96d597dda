/* fuzz_drv_frames.c: libFuzzer harness for the core's frame handler.
 *
 * The input is a stream of records, each starting with an op byte:
 *   op % 4 == 0: frame: id (2 bytes, masked to 11 bits), len (1), flags (1), data (len)
 *   op % 4 == 1: fast tick: encoder step (1 byte, signed) and an index pulse flag
 *   op % 4 == 2: drv_poll after advancing the clock by (byte * 50) us
 *   op % 4 == 3: port faults: bus-off, transmit queue full, storage failure
 * Frames get ids biased towards the protocol's bases (op bit 2) so most of
 * them reach the decoders. After every record the drive must be in a defined
 * state: state <= Bootloader, the applied current finite and within the largest
 * current limit params.toml allows, every parameter value inside its [min, max]
 * (floats never NaN). ASan and UBSan flag any memory or undefined-behaviour
 * error; a violated invariant aborts. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "drv.h"
#include "fake_port.h"
#include "fuzz_common.h"

static const uint16_t bases[] = {AD_MSG_SYNC_BASE,       AD_MSG_ACC_REF_C8_BASE, AD_MSG_ACC_REF_FD16_BASE,
                                 AD_MSG_ACC_REF_FD32_BASE, AD_MSG_ACC_REF_FD64_BASE, AD_MSG_COMMAND_BASE,
                                 AD_MSG_PARAM_REQ_BASE,  AD_MSG_BL_CMD_BASE,     AD_MSG_FB_MOTION_BASE,
                                 AD_MSG_HEARTBEAT_BASE};

int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n);
int LLVMFuzzerTestOneInput(const uint8_t *in, size_t n)
{
    static drv_t drv;
    static struct ad_port_ctx port;
    fuzz_fresh_drive(&drv, &port);
    size_t i = 0;
    uint8_t data[64];
    while (i < n) {
        uint8_t op = in[i++];
        switch (op & 3u) {
        case 0: {
            if (i + 4 > n)
                return 0;
            uint16_t id = (uint16_t)((in[i] | (in[i + 1] << 8)) & 0x7FF);
            if (op & 4u)
                id = (uint16_t)(bases[in[i] % (sizeof bases / sizeof bases[0])] | (in[i + 1] & 0x1Fu));
            uint8_t len = (uint8_t)(in[i + 2] % 65u);
            uint8_t flags = in[i + 3] & 3u;
            i += 4;
            size_t k = n - i < len ? n - i : len;
            memset(data, 0, sizeof data);
            memcpy(data, in + i, k);
            i += k;
            (void)drv_rx_frame(&drv, id, data, len, flags);
            break;
        }
        case 1:
            if (i < n) {
                port.enc16 = (uint16_t)(port.enc16 + (int8_t)in[i]);
                i++;
            }
            if (op & 4u) {
                port.index_pending = true;
                port.index16 = port.enc16;
            }
            port.t_us += drv_fast_period_us(&drv);
            drv_fast_isr(&drv);
            break;
        case 2:
            if (i < n)
                port.t_us += 50u * in[i++];
            drv_poll(&drv);
            break;
        default:
            port.bus_off = (op & 4u) != 0u;
            port.tx_full = (op & 8u) != 0u;
            port.storage_fail = (op & 16u) != 0u;
            break;
        }
        fuzz_check_drive(&drv, port.cur_A);
    }
    return 0;
}
