/* g4_fdcan.c: see g4_fdcan.h. Message RAM element layout (RM0440 44.3.3):
 *   standard filter: SFT[31:30] (0 range), SFEC[29:27] (1 store in Rx FIFO 0),
 *                    SFID1[26:16], SFID2[10:0]
 *   Rx element: R0 ESI[31] XTD[30] RTR[29] ID[28:18] (standard id);
 *               R1 FDF[21] BRS[20] DLC[19:16]; data from word 2
 *   Tx element: T0 as R0; T1 EFC[23] FDF[21] BRS[20] DLC[19:16]; data from word 2 */
#include "g4_fdcan.h"

#include <string.h>

#include "board.h"
#include "stm32g4_regs.h"

#define RAM_WORD(ofs) AD_REG(SRAMCAN_BASE, (uint32_t)(ofs))

static g4_fdcan_stats_t st;
static g4_fdcan_config_t conf;
static uint32_t bus_off_since_us;
static bool bus_off_pending;

static const uint8_t dlc_len[16] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64};

uint8_t g4_can_dlc_to_len(uint8_t dlc)
{
    return dlc_len[dlc & 15u];
}

uint8_t g4_can_len_to_dlc(uint8_t len)
{
    for (uint8_t d = 0; d < 16u; d++) {
        if (dlc_len[d] >= len)
            return d;
    }
    return 15u;
}

static bool wait_cccr(uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0; i < 1000000u; i++) {
        if ((FDCAN1_CCCR & mask) == want)
            return true;
    }
    return false;
}

int g4_fdcan_init(const g4_fdcan_config_t *cfg)
{
    conf = *cfg;
    memset(&st, 0, sizeof st);
    if (!g4_can_timing(BOARD_PCLK1_HZ, cfg->nominal_bps, 800u, &g4_can_nominal_limits, &st.nom))
        return -1;
    if (!g4_can_timing(BOARD_PCLK1_HZ, cfg->data_bps, 800u, &g4_can_data_limits, &st.data))
        return -1;
    RCC_CCIPR = (RCC_CCIPR & ~AD_MSK(RCC_CCIPR_FDCANSEL)) | AD_VAL(RCC_CCIPR_FDCANSEL, RCC_FDCANSEL_PCLK1);
    RCC_APB1ENR1 |= AD_MSK(RCC_APB1ENR1_FDCANEN);
    RCC_APB1RSTR1 |= AD_MSK(RCC_APB1RSTR1_FDCANRST);
    RCC_APB1RSTR1 &= ~AD_MSK(RCC_APB1RSTR1_FDCANRST);

    FDCAN1_CCCR |= AD_MSK(FDCAN_CCCR_INIT);
    if (!wait_cccr(AD_MSK(FDCAN_CCCR_INIT), AD_MSK(FDCAN_CCCR_INIT)))
        return -1;
    FDCAN1_CCCR |= AD_MSK(FDCAN_CCCR_CCE);
    FDCAN1_CKDIV = AD_VAL(FDCAN_CKDIV_PDIV, 0u);
    uint32_t cccr = FDCAN1_CCCR & ~(AD_MSK(FDCAN_CCCR_FDOE) | AD_MSK(FDCAN_CCCR_BRSE) | AD_MSK(FDCAN_CCCR_DAR) |
                                    AD_MSK(FDCAN_CCCR_PXHD));
    if (cfg->fd)
        cccr |= AD_MSK(FDCAN_CCCR_FDOE);
    if (cfg->fd && cfg->data_bps != cfg->nominal_bps)
        cccr |= AD_MSK(FDCAN_CCCR_BRSE);
    FDCAN1_CCCR = cccr;
    FDCAN1_NBTP = AD_VAL(FDCAN_NBTP_NSJW, st.nom.sjw - 1u) | AD_VAL(FDCAN_NBTP_NBRP, st.nom.brp - 1u) |
                  AD_VAL(FDCAN_NBTP_NTSEG1, st.nom.seg1 - 1u) | AD_VAL(FDCAN_NBTP_NTSEG2, st.nom.seg2 - 1u);
    uint32_t dbtp = AD_VAL(FDCAN_DBTP_DSJW, st.data.sjw - 1u) | AD_VAL(FDCAN_DBTP_DBRP, st.data.brp - 1u) |
                    AD_VAL(FDCAN_DBTP_DTSEG1, st.data.seg1 - 1u) | AD_VAL(FDCAN_DBTP_DTSEG2, st.data.seg2 - 1u);
    if (cfg->data_bps >= 2000000u) {
        dbtp |= AD_MSK(FDCAN_DBTP_TDC);
        FDCAN1_TDCR = AD_VAL(FDCAN_TDCR_TDCO, (uint32_t)st.data.brp * st.data.seg1) | AD_VAL(FDCAN_TDCR_TDCF, 0u);
    }
    FDCAN1_DBTP = dbtp;

    for (uint32_t o = 0; o < FDCAN_RAM_SIZE; o += 4u)
        RAM_WORD(o) = 0u;
    uint32_t n = cfg->n_ranges > G4_CAN_MAX_RANGES ? G4_CAN_MAX_RANGES : cfg->n_ranges;
    for (uint32_t i = 0; i < n; i++) {
        /* SFT 0 (range), SFEC 1 (store in Rx FIFO 0), SFID1, SFID2 */
        RAM_WORD(FDCAN_RAM_FLSSA + 4u * i) = (1u << 27) | ((uint32_t)(cfg->range_lo[i] & 0x7FFu) << 16) |
                                             (uint32_t)(cfg->range_hi[i] & 0x7FFu);
    }
    FDCAN1_RXGFC = AD_VAL(FDCAN_RXGFC_LSS, n) | AD_VAL(FDCAN_RXGFC_LSE, 0u) | AD_VAL(FDCAN_RXGFC_ANFS, 2u) |
                   AD_VAL(FDCAN_RXGFC_ANFE, 2u) | AD_MSK(FDCAN_RXGFC_RRFS) | AD_MSK(FDCAN_RXGFC_RRFE);
    /* Tx queue mode: the pending buffer with the lowest id goes first (RM0440 FDCAN, TXBC.TFQM), so a
     * drive's feedback never waits behind its own heartbeat or parameter answer on a loaded bus. */
    FDCAN1_TXBC = AD_MSK(FDCAN_TXBC_TFQM);
    FDCAN1_IE = 0u;   /* polled */
    FDCAN1_CCCR &= ~AD_MSK(FDCAN_CCCR_INIT);
    if (!wait_cccr(AD_MSK(FDCAN_CCCR_INIT), 0u))
        return -1;
    return 0;
}

int g4_fdcan_tx(uint16_t id, const uint8_t *data, uint8_t len, uint8_t flags)
{
    bool fd = (flags & G4_CAN_FD) != 0u && conf.fd;
    if (len > (fd ? 64u : 8u) || id > 0x7FFu)
        return -1;
    uint32_t fqs = FDCAN1_TXFQS;
    if (fqs & AD_MSK(FDCAN_TXFQS_TFQF)) {
        st.tx_full++;
        return -1;
    }
    uint32_t pi = AD_GET(FDCAN_TXFQS_TFQPI, fqs);
    uint32_t base = FDCAN_RAM_TBSA + pi * FDCAN_RAM_ELEMENT_BYTES;
    uint8_t dlc = g4_can_len_to_dlc(len);
    uint8_t full = g4_can_dlc_to_len(dlc);
    RAM_WORD(base) = (uint32_t)id << 18;
    RAM_WORD(base + 4u) = ((uint32_t)dlc << 16) | (fd ? (1u << 21) : 0u) |
                          ((fd && (flags & G4_CAN_BRS) != 0u) ? (1u << 20) : 0u);
    for (uint32_t i = 0; i < full; i += 4u) {
        uint32_t w = 0u;
        for (uint32_t k = 0; k < 4u; k++) {
            if (i + k < len)
                w |= (uint32_t)data[i + k] << (8u * k);
        }
        RAM_WORD(base + 8u + i) = w;
    }
    FDCAN1_TXBAR = AD_VAL(FDCAN_TXBAR_AR, 1u << pi);
    st.tx++;
    return 0;
}

bool g4_fdcan_rx(uint16_t *id, uint8_t *data, uint8_t *len, uint8_t *flags)
{
    uint32_t s = FDCAN1_RXF0S;
    if (s & AD_MSK(FDCAN_RXF0S_RF0L)) {
        st.rx_lost++;
        FDCAN1_IR = AD_MSK(FDCAN_IR_RF0L);
    }
    if (AD_GET(FDCAN_RXF0S_F0FL, s) == 0u)
        return false;
    uint32_t gi = AD_GET(FDCAN_RXF0S_F0GI, s);
    uint32_t base = FDCAN_RAM_F0SA + gi * FDCAN_RAM_ELEMENT_BYTES;
    uint32_t r0 = RAM_WORD(base), r1 = RAM_WORD(base + 4u);
    *id = (uint16_t)((r0 >> 18) & 0x7FFu);
    bool fdf = (r1 >> 21) & 1u;
    uint8_t n = g4_can_dlc_to_len((uint8_t)((r1 >> 16) & 15u));
    if (!fdf && n > 8u)
        n = 8u;
    for (uint32_t i = 0; i < n; i += 4u) {
        uint32_t w = RAM_WORD(base + 8u + i);
        for (uint32_t k = 0; k < 4u && i + k < n; k++)
            data[i + k] = (uint8_t)(w >> (8u * k));
    }
    *len = n;
    *flags = (uint8_t)((fdf ? G4_CAN_FD : 0u) | (((r1 >> 20) & 1u) ? G4_CAN_BRS : 0u));
    FDCAN1_RXF0A = AD_VAL(FDCAN_RXF0A_F0AI, gi);
    st.rx++;
    return true;
}

void g4_fdcan_poll(uint32_t now_us)
{
    uint32_t ecr = FDCAN1_ECR, psr = FDCAN1_PSR;
    st.tec = (uint8_t)AD_GET(FDCAN_ECR_TEC, ecr);
    st.rec = (uint8_t)AD_GET(FDCAN_ECR_REC, ecr);
    uint8_t lec = (uint8_t)AD_GET(FDCAN_PSR_LEC, psr);
    if (lec != 7u) /* 7 = no change since the last read */
        st.lec = lec;
    uint8_t dlec = (uint8_t)AD_GET(FDCAN_PSR_DLEC, psr);
    if (dlec != 7u)
        st.dlec = dlec;
    st.error_passive = AD_GET(FDCAN_PSR_EP, psr) != 0u;
    st.warning = AD_GET(FDCAN_PSR_EW, psr) != 0u;
    st.bus_off = AD_GET(FDCAN_PSR_BO, psr) != 0u;
    if (st.bus_off && (FDCAN1_CCCR & AD_MSK(FDCAN_CCCR_INIT))) {
        if (!bus_off_pending) {
            bus_off_pending = true;
            bus_off_since_us = now_us;
            st.bus_off_events++;
        } else if (now_us - bus_off_since_us >= conf.holdoff_us) {
            FDCAN1_CCCR &= ~AD_MSK(FDCAN_CCCR_INIT); /* start the 128 x 11 bit recovery */
            bus_off_pending = false;
            st.recoveries++;
        }
    }
    if (FDCAN1_IR & AD_MSK(FDCAN_IR_BO))
        FDCAN1_IR = AD_MSK(FDCAN_IR_BO);
}

bool g4_fdcan_tx_idle(void)
{
    return AD_GET(FDCAN_TXBRP_TRP, FDCAN1_TXBRP) == 0u; /* TXFQS.TFFL reads 0 in Tx queue mode */
}

const g4_fdcan_stats_t *g4_fdcan_stats(void)
{
    return &st;
}
