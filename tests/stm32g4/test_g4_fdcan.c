/* test_g4_fdcan.c: the FDCAN1 driver's register programming on a fake register
 * space (fakes/fake_regs.h): bit timing, filters, Tx/Rx message-RAM elements,
 * FIFO indices, bus-off recovery, error counters. The fake is plain memory, so
 * this checks what the driver writes and how it reads what the hardware would
 * write; the hardware behaviour itself is RM0440's. */
#include <string.h>

#include "ad_test.h"
#include "fake_regs.h"
#include "g4_fdcan.h"
#include "stm32g4_regs.h"

#define RAMW(ofs) AD_REG(SRAMCAN_BASE, ofs)

static g4_fdcan_config_t cfg(void)
{
    g4_fdcan_config_t c = {1000000u, 5000000u, true, 2u, {0x000u, 0x300u}, {0x0DFu, 0x31Fu}, 10000u};
    return c;
}

static void test_init_registers(void)
{
    fake_regs_clear();
    g4_fdcan_config_t c = cfg();
    AD_CHECK_EQ_INT(g4_fdcan_init(&c), 0);
    AD_CHECK_EQ_INT(FDCAN1_NBTP, (33u << 25) | (0u << 16) | (134u << 8) | 33u);
    AD_CHECK_EQ_INT(FDCAN1_DBTP, (1u << 23) | (0u << 16) | (25u << 8) | (6u << 4) | 6u);
    AD_CHECK_EQ_INT(FDCAN1_TDCR, 26u << 8);
    AD_CHECK((FDCAN1_CCCR & (1u << 8)) != 0u);  /* FDOE */
    AD_CHECK((FDCAN1_CCCR & (1u << 9)) != 0u);  /* BRSE */
    AD_CHECK((FDCAN1_CCCR & 1u) == 0u);         /* INIT left */
    AD_CHECK((FDCAN1_CCCR & (1u << 6)) == 0u);  /* DAR = 0: automatic retransmission */
    AD_CHECK_EQ_INT((RCC_CCIPR >> 24) & 3u, 2u); /* FDCANSEL = PCLK1 */
    AD_CHECK((RCC_APB1ENR1 & (1u << 25)) != 0u);
    AD_CHECK_EQ_INT(RAMW(0x000), (1u << 27) | (0x000u << 16) | 0x0DFu);
    AD_CHECK_EQ_INT(RAMW(0x004), (1u << 27) | (0x300u << 16) | 0x31Fu);
    AD_CHECK_EQ_INT(RAMW(0x008), 0u);
    AD_CHECK_EQ_INT(FDCAN1_RXGFC, (2u << 16) | (2u << 4) | (2u << 2) | 2u | 1u);
    AD_CHECK_EQ_INT(FDCAN1_TXBC, 1u << 24); /* TFQM: Tx queue, lowest id first */
    FDCAN1_TXBRP = 4u;                      /* buffer 2 pending */
    AD_CHECK(!g4_fdcan_tx_idle());
    FDCAN1_TXBRP = 0u;
    AD_CHECK(g4_fdcan_tx_idle());
    const g4_fdcan_stats_t *s = g4_fdcan_stats();
    AD_CHECK_EQ_INT(s->nom.brp * (1u + s->nom.seg1 + s->nom.seg2), 170u);
    AD_CHECK_EQ_INT(s->data.brp * (1u + s->data.seg1 + s->data.seg2), 34u);
    c.data_bps = 3000000u; /* no exact timing at 170 MHz */
    AD_CHECK_EQ_INT(g4_fdcan_init(&c), -1);
}

static void test_tx_element(void)
{
    fake_regs_clear();
    g4_fdcan_config_t c = cfg();
    AD_CHECK_EQ_INT(g4_fdcan_init(&c), 0);
    FDCAN1_TXFQS = 3u | (1u << 16); /* 3 free, put index 1 */
    uint8_t d[13];
    for (int i = 0; i < 13; i++)
        d[i] = (uint8_t)(0xA0 + i);
    AD_CHECK_EQ_INT(g4_fdcan_tx(0x123u, d, 13u, G4_CAN_FD | G4_CAN_BRS), 0);
    uint32_t e = FDCAN_RAM_TBSA + FDCAN_RAM_ELEMENT_BYTES;
    AD_CHECK_EQ_INT(RAMW(e), 0x123u << 18);
    AD_CHECK_EQ_INT(RAMW(e + 4u), (10u << 16) | (1u << 21) | (1u << 20)); /* DLC 10 = 16 bytes */
    AD_CHECK_EQ_INT(RAMW(e + 8u), 0xA3A2A1A0u);
    AD_CHECK_EQ_INT(RAMW(e + 20u), 0x000000ACu); /* byte 12, then zero padding */
    AD_CHECK_EQ_INT(FDCAN1_TXBAR, 2u);
    AD_CHECK_EQ_INT(g4_fdcan_tx(0x0E1u, d, 9u, 0u), -1);        /* classic > 8 bytes */
    AD_CHECK_EQ_INT(g4_fdcan_tx(0x800u, d, 8u, 0u), -1);        /* not an 11-bit id */
    AD_CHECK_EQ_INT(g4_fdcan_tx(0x0E1u, d, 8u, 0u), 0);         /* classic */
    AD_CHECK_EQ_INT(RAMW(e + 4u), 8u << 16);
    FDCAN1_TXFQS = 1u << 21; /* queue full */
    AD_CHECK_EQ_INT(g4_fdcan_tx(0x0E1u, d, 8u, 0u), -1);
    AD_CHECK_EQ_INT(g4_fdcan_stats()->tx_full, 1);
    AD_CHECK_EQ_INT(g4_fdcan_stats()->tx, 2);
}

static void test_rx_element(void)
{
    fake_regs_clear();
    g4_fdcan_config_t c = cfg();
    AD_CHECK_EQ_INT(g4_fdcan_init(&c), 0);
    uint16_t id;
    uint8_t data[64], len, flags;
    AD_CHECK(!g4_fdcan_rx(&id, data, &len, &flags)); /* empty */
    uint32_t e = FDCAN_RAM_F0SA + 2u * FDCAN_RAM_ELEMENT_BYTES;
    RAMW(e) = 0x0C5u << 18;
    RAMW(e + 4u) = (15u << 16) | (1u << 21) | (1u << 20);
    for (uint32_t w = 0; w < 16u; w++)
        RAMW(e + 8u + 4u * w) = 0x03020100u + 0x04040404u * w;
    FDCAN1_RXF0S = 1u | (2u << 8);
    AD_CHECK(g4_fdcan_rx(&id, data, &len, &flags));
    AD_CHECK_EQ_INT(id, 0x0C5u);
    AD_CHECK_EQ_INT(len, 64);
    AD_CHECK_EQ_INT(flags, G4_CAN_FD | G4_CAN_BRS);
    int ok = 1;
    for (int i = 0; i < 64; i++)
        ok &= data[i] == (uint8_t)i;
    AD_CHECK(ok);
    AD_CHECK_EQ_INT(FDCAN1_RXF0A, 2u);
    /* classic frame with DLC 12 carries 8 bytes */
    RAMW(e + 4u) = 12u << 16;
    AD_CHECK(g4_fdcan_rx(&id, data, &len, &flags));
    AD_CHECK_EQ_INT(len, 8);
    AD_CHECK_EQ_INT(flags, 0);
    /* message lost flag: counted and cleared */
    FDCAN1_RXF0S = 1u << 25;
    AD_CHECK(!g4_fdcan_rx(&id, data, &len, &flags));
    AD_CHECK_EQ_INT(g4_fdcan_stats()->rx_lost, 1);
    AD_CHECK_EQ_INT(FDCAN1_IR, 1u << 2);
    AD_CHECK_EQ_INT(g4_fdcan_stats()->rx, 2);
}

static void test_bus_off_recovery_and_counters(void)
{
    fake_regs_clear();
    g4_fdcan_config_t c = cfg();
    AD_CHECK_EQ_INT(g4_fdcan_init(&c), 0);
    FDCAN1_ECR = 200u | (100u << 8);
    FDCAN1_PSR = 3u; /* LEC 3: form error */
    g4_fdcan_poll(0u);
    const g4_fdcan_stats_t *s = g4_fdcan_stats();
    AD_CHECK_EQ_INT(s->tec, 200);
    AD_CHECK_EQ_INT(s->rec, 100);
    AD_CHECK_EQ_INT(s->lec, 3);
    FDCAN1_PSR = 7u; /* no change since the last read: keeps the last code */
    g4_fdcan_poll(1u);
    AD_CHECK_EQ_INT(s->lec, 3);
    /* bus-off: the hardware sets PSR.BO and CCCR.INIT */
    FDCAN1_PSR = (1u << 7) | 7u;
    FDCAN1_CCCR |= 1u;
    g4_fdcan_poll(1000u);
    AD_CHECK(s->bus_off);
    AD_CHECK_EQ_INT(s->bus_off_events, 1);
    g4_fdcan_poll(10999u);
    AD_CHECK_EQ_INT(FDCAN1_CCCR & 1u, 1u); /* still holding off */
    g4_fdcan_poll(11000u);
    AD_CHECK_EQ_INT(FDCAN1_CCCR & 1u, 0u); /* recovery started */
    AD_CHECK_EQ_INT(s->recoveries, 1);
    g4_fdcan_poll(11500u); /* BO stays set during the 128 x 11 bit recovery: no new event */
    AD_CHECK_EQ_INT(s->bus_off_events, 1);
    FDCAN1_PSR = 7u;
    g4_fdcan_poll(13000u);
    AD_CHECK(!s->bus_off);
}

static void test_dlc_table(void)
{
    static const uint8_t lens[] = {0, 1, 7, 8, 9, 12, 13, 16, 17, 20, 24, 25, 32, 33, 48, 49, 64};
    static const uint8_t dlcs[] = {0, 1, 7, 8, 9, 9, 10, 10, 11, 11, 12, 13, 13, 14, 14, 15, 15};
    for (unsigned i = 0; i < sizeof lens; i++) {
        AD_CHECK_EQ_INT(g4_can_len_to_dlc(lens[i]), dlcs[i]);
        AD_CHECK(g4_can_dlc_to_len(dlcs[i]) >= lens[i]);
    }
}

AD_TEST_MAIN(AD_RUN(test_init_registers); AD_RUN(test_tx_element); AD_RUN(test_rx_element);
             AD_RUN(test_bus_off_recovery_and_counters); AD_RUN(test_dlc_table))
