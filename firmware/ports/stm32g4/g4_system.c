/* g4_system.c: clocks, GPIO, time base, watchdog, reset, mailbox (RM0440). */
#include "g4_system.h"

#include "board.h"

__attribute__((section(".mailbox"))) volatile g4_mailbox_t g4_mailbox;

void g4_mailbox_write(uint32_t request, uint32_t node_id)
{
    g4_mailbox.magic = G4_MB_MAGIC;
    g4_mailbox.request = request;
    g4_mailbox.node_id = node_id;
    g4_mailbox.check = ~(G4_MB_MAGIC ^ request ^ node_id);
}

uint32_t g4_mailbox_take(uint32_t *node_id)
{
    uint32_t m = g4_mailbox.magic, r = g4_mailbox.request, n = g4_mailbox.node_id, c = g4_mailbox.check;
    g4_mailbox.magic = 0u;
    g4_mailbox.check = 0u;
    if (m != G4_MB_MAGIC || c != ~(m ^ r ^ n) || n > 31u)
        return 0u;
    *node_id = n;
    return r;
}

static bool wait_set(const volatile uint32_t *reg, uint32_t mask, uint32_t want, uint32_t loops)
{
    while (loops-- > 0u) {
        if ((*reg & mask) == want)
            return true;
    }
    return false;
}

bool g4_clock_init(void)
{
    RCC_APB1ENR1 |= AD_MSK(RCC_APB1ENR1_PWREN);
    RCC_AHB1ENR |= AD_MSK(RCC_AHB1ENR_FLASHEN);
    (void)RCC_APB1ENR1;
    /* Range 1 (VOS = 1, the reset value) is required; boost mode (R1MODE = 0)
     * for 170 MHz. RM0440 6.1.5: set HPRE /2 before switching to > 80 MHz in
     * boost mode, wait 1 us at the new frequency, then HPRE /1. */
    PWR_CR1 = (PWR_CR1 & ~AD_MSK(PWR_CR1_VOS)) | AD_VAL(PWR_CR1_VOS, 1u);
    (void)wait_set(&PWR_SR2, AD_MSK(PWR_SR2_VOSF), 0u, 100000u);
    RCC_CFGR = (RCC_CFGR & ~AD_MSK(RCC_CFGR_HPRE)) | AD_VAL(RCC_CFGR_HPRE, RCC_HPRE_DIV2);
    PWR_CR5 &= ~AD_MSK(PWR_CR5_R1MODE);
    /* 4 wait states for 170 MHz in boost mode (RM0440 table 9), caches, prefetch. */
    FLASH_ACR = AD_VAL(FLASH_ACR_LATENCY, 4u) | AD_MSK(FLASH_ACR_PRFTEN) | AD_MSK(FLASH_ACR_ICEN) |
                AD_MSK(FLASH_ACR_DCEN);
    (void)wait_set(&FLASH_ACR, AD_MSK(FLASH_ACR_LATENCY), AD_VAL(FLASH_ACR_LATENCY, 4u), 100000u);

    RCC_CR |= AD_MSK(RCC_CR_HSEON);
    bool hse = wait_set(&RCC_CR, AD_MSK(RCC_CR_HSERDY), AD_MSK(RCC_CR_HSERDY), 2000000u);
    uint32_t src, m_div;
    if (hse) {
        src = RCC_PLLSRC_HSE;
        m_div = BOARD_HSE_HZ / 4000000u; /* 4 MHz PLL input */
    } else {
        RCC_CR &= ~AD_MSK(RCC_CR_HSEON);
        RCC_CR |= AD_MSK(RCC_CR_HSION);
        (void)wait_set(&RCC_CR, AD_MSK(RCC_CR_HSIRDY), AD_MSK(RCC_CR_HSIRDY), 100000u);
        src = RCC_PLLSRC_HSI16;
        m_div = 4u;
    }
    RCC_CR &= ~AD_MSK(RCC_CR_PLLON);
    (void)wait_set(&RCC_CR, AD_MSK(RCC_CR_PLLRDY), 0u, 100000u);
    /* VCO = 4 MHz * 85 = 340 MHz, R = /2 -> 170 MHz (PLLR code 0 = /2). */
    RCC_PLLCFGR = AD_VAL(RCC_PLLCFGR_PLLSRC, src) | AD_VAL(RCC_PLLCFGR_PLLM, m_div - 1u) |
                  AD_VAL(RCC_PLLCFGR_PLLN, 85u) | AD_VAL(RCC_PLLCFGR_PLLR, 0u) | AD_MSK(RCC_PLLCFGR_PLLREN);
    RCC_CR |= AD_MSK(RCC_CR_PLLON);
    if (wait_set(&RCC_CR, AD_MSK(RCC_CR_PLLRDY), AD_MSK(RCC_CR_PLLRDY), 100000u)) {
        RCC_CFGR = (RCC_CFGR & ~AD_MSK(RCC_CFGR_SW)) | AD_VAL(RCC_CFGR_SW, RCC_SW_PLL);
        (void)wait_set(&RCC_CFGR, AD_MSK(RCC_CFGR_SWS), AD_VAL(RCC_CFGR_SWS, RCC_SW_PLL), 100000u);
    }
    for (volatile uint32_t i = 0; i < 200u; i++) { /* >= 1 us at 85 MHz */
    }
    RCC_CFGR &= ~(AD_MSK(RCC_CFGR_HPRE) | AD_MSK(RCC_CFGR_PPRE1) | AD_MSK(RCC_CFGR_PPRE2));
    return hse;
}

void g4_pin(uint32_t port, uint32_t pin, g4_pin_mode_t mode, uint32_t af, uint32_t pull)
{
    uint32_t sh2 = AD_ARR_POS(GPIO_MODER_MODER0, GPIO_MODER_MODER_STRIDE, 0u, pin);
    if (pin < 8u) {
        uint32_t sh = AD_ARR_POS(GPIO_AFRL_AFRL0, GPIO_AFRL_AFRL_STRIDE, 0u, pin);
        AD_REG(port, GPIO_AFRL_OFFSET) = (AD_REG(port, GPIO_AFRL_OFFSET) & ~(0xFu << sh)) | ((af & 0xFu) << sh);
    } else {
        uint32_t sh = AD_ARR_POS(GPIO_AFRH_AFRH8, GPIO_AFRH_AFRH_STRIDE, 8u, pin);
        AD_REG(port, GPIO_AFRH_OFFSET) = (AD_REG(port, GPIO_AFRH_OFFSET) & ~(0xFu << sh)) | ((af & 0xFu) << sh);
    }
    AD_REG(port, GPIO_PUPDR_OFFSET) = (AD_REG(port, GPIO_PUPDR_OFFSET) & ~(3u << sh2)) | ((pull & 3u) << sh2);
    AD_REG(port, GPIO_OSPEEDR_OFFSET) |= 3u << sh2;
    AD_REG(port, GPIO_MODER_OFFSET) = (AD_REG(port, GPIO_MODER_OFFSET) & ~(3u << sh2)) | ((uint32_t)mode << sh2);
}

void g4_pin_write(uint32_t port, uint32_t pin, bool high)
{
    uint32_t pos = high ? AD_ARR_POS(GPIO_BSRR_BS0, GPIO_BSRR_BS_STRIDE, 0u, pin)
                        : AD_ARR_POS(GPIO_BSRR_BR0, GPIO_BSRR_BR_STRIDE, 0u, pin);
    AD_REG(port, GPIO_BSRR_OFFSET) = 1u << pos;
}

static volatile uint32_t g4_ms;

void SysTick_Handler(void);
void SysTick_Handler(void)
{
    g4_ms++;
}

void g4_time_init(void)
{
    SYST_RVR = BOARD_SYSCLK_HZ / 1000u - 1u;
    SYST_CVR = 0u;
    SYST_CSR = AD_MSK(SYST_CSR_ENABLE) | AD_MSK(SYST_CSR_TICKINT) | AD_MSK(SYST_CSR_CLKSOURCE);
}

uint32_t g4_time_us(void)
{
    uint32_t ms, cvr;
    do {
        ms = g4_ms;
        cvr = SYST_CVR;
    } while (ms != g4_ms);
    uint32_t sub_us = (BOARD_SYSCLK_HZ / 1000u - 1u - cvr) / (BOARD_SYSCLK_HZ / 1000000u);
    return ms * 1000u + sub_us; /* modulo 2^32, consistent across the wrap */
}

void g4_delay_us(uint32_t us)
{
    uint32_t t0 = g4_time_us();
    while (g4_time_us() - t0 < us) {
    }
}

void g4_iwdg_start(uint32_t prescaler_code, uint32_t reload)
{
    IWDG_KR = IWDG_KEY_ENABLE;
    IWDG_KR = IWDG_KEY_ACCESS;
    IWDG_PR = AD_VAL(IWDG_PR_PR, prescaler_code);
    IWDG_RLR = AD_VAL(IWDG_RLR_RL, reload);
    (void)wait_set(&IWDG_SR, AD_MSK(IWDG_SR_PVU) | AD_MSK(IWDG_SR_RVU), 0u, 1000000u);
    IWDG_KR = IWDG_KEY_RELOAD;
}

void g4_iwdg_kick(void)
{
    IWDG_KR = IWDG_KEY_RELOAD;
}

void g4_cycles_init(void)
{
    DCB_DEMCR |= AD_MSK(DCB_DEMCR_TRCENA);
    DWT_CYCCNT = 0u;
    DWT_CTRL |= AD_MSK(DWT_CTRL_CYCCNTENA);
}

uint32_t g4_cycles(void)
{
    return DWT_CYCCNT;
}

void g4_system_reset(void)
{
    __asm volatile("dsb" ::: "memory");
    SCB_AIRCR = AD_VAL(SCB_AIRCR_VECTKEY, SCB_AIRCR_VECTKEY_VALUE) | AD_MSK(SCB_AIRCR_SYSRESETREQ);
    __asm volatile("dsb" ::: "memory");
    for (;;) {
    }
}
