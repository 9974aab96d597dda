/* g4_console.c: USART2 console, 115200 8N1, polled from the main loop.
 *
 * One-letter commands (a line ending is not needed):
 *   s  status: drive state and faults, fast-tick cycles (last / max), CAN
 *      counters (rx, tx, tx full, rx lost, TEC, REC, last error code,
 *      bus-off events, recoveries), flash refused / errors
 *   b  enter the bootloader (as the CAN EnterBootloader command)
 *   r  reset
 *   ?  help
 * Output goes through a 256-byte ring drained one character per main-loop pass
 * (g4_console_poll): a status line (about 200 characters, 17 ms on the wire)
 * never stalls the loop that empties the 3-frame CAN receive FIFO. Characters
 * that do not fit are dropped and counted (g4_console_dropped). */
#include "g4_console.h"

#include "board.h"
#include "g4_system.h"
#include "stm32g4_regs.h"

#define U2(ofs) AD_REG(USART2_BASE, ofs)

void g4_console_init(void)
{
    RCC_APB1ENR1 |= AD_MSK(RCC_APB1ENR1_USART2EN);
    RCC_CCIPR &= ~AD_MSK(RCC_CCIPR_USART2SEL); /* PCLK1 */
    (void)RCC_APB1ENR1;
    g4_pin(GPIOA_BASE, BOARD_UART_TX_PIN, G4_PIN_AF, BOARD_UART_AF, 0u);
    g4_pin(GPIOA_BASE, BOARD_UART_RX_PIN, G4_PIN_AF, BOARD_UART_AF, 1u);
    U2(USART_CR1_OFFSET) = 0u;
    /* 170 MHz / 115200 = 1475.7 -> 1476: +0.02 % */
    U2(USART_BRR_OFFSET) = AD_VAL(USART_BRR_BRR, (BOARD_PCLK1_HZ + BOARD_UART_BAUD / 2u) / BOARD_UART_BAUD);
    U2(USART_CR1_OFFSET) = AD_MSK(USART_CR1_UE) | AD_MSK(USART_CR1_RE) | AD_MSK(USART_CR1_TE);
}

#define CON_RING 256u /* power of two */
static char ring[CON_RING];
static uint32_t ring_w, ring_r;
uint32_t g4_console_dropped;

void g4_console_putc(char c)
{
    if (ring_w - ring_r >= CON_RING) {
        g4_console_dropped++;
        return;
    }
    ring[ring_w++ & (CON_RING - 1u)] = c;
}

void g4_console_poll(void)
{
    if (ring_r != ring_w && (U2(USART_ISR_OFFSET) & AD_MSK(USART_ISR_TXE)))
        U2(USART_TDR_OFFSET) = (uint8_t)ring[ring_r++ & (CON_RING - 1u)];
}

void g4_console_puts(const char *s)
{
    while (*s)
        g4_console_putc(*s++);
}

void g4_console_putu(uint32_t v)
{
    char b[11];
    int n = 0;
    do {
        b[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u);
    while (n > 0)
        g4_console_putc(b[--n]);
}

void g4_console_kv(const char *key, uint32_t v)
{
    g4_console_putc(' ');
    g4_console_puts(key);
    g4_console_putc('=');
    g4_console_putu(v);
}

int g4_console_getc(void)
{
    uint32_t isr = U2(USART_ISR_OFFSET);
    if (isr & (AD_MSK(USART_ISR_ORE) | AD_MSK(USART_ISR_FE)))
        U2(USART_ICR_OFFSET) = AD_MSK(USART_ICR_ORECF) | AD_MSK(USART_ICR_FECF);
    if (isr & AD_MSK(USART_ISR_RXNE))
        return (int)(U2(USART_RDR_OFFSET) & 0xFFu);
    return -1;
}
