/* startup.c: vector table and reset handler for the STM32G431/G474 images
 * (application and bootloader). The reset handler enables the FPU (CP10/CP11
 * full access) before any float instruction, copies .data from its load
 * address in flash, clears .bss and calls main(). Unused interrupts and
 * faults go to Default_Handler, which resets the MCU: the bootloader then
 * decides again (a crashing application cannot lock the board out). */
#include <stdint.h>

#include "stm32g4_regs.h"

/* Linker symbols (ld/sections.ld); only their addresses are used. */
extern uint32_t __data_start[], __data_end[], __data_load[], __bss_start[], __bss_end[], __stack_top[];
int main(void);
void Reset_Handler(void);
void Default_Handler(void);

/* Handlers an image may define (weak: default when absent). */
void NMI_Handler(void) __attribute__((weak, alias("Default_Handler")));
void HardFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));
void TIM6_DAC_IRQHandler(void) __attribute__((weak, alias("Default_Handler")));
void FDCAN1_IT0_IRQHandler(void) __attribute__((weak, alias("Default_Handler")));
void TIM2_IRQHandler(void) __attribute__((weak, alias("Default_Handler")));
void USART2_IRQHandler(void) __attribute__((weak, alias("Default_Handler")));

typedef void (*vector_t)(void);

__attribute__((section(".isr_vector"), used)) const vector_t g4_vectors[16u + STM32G4_IRQ_COUNT] = {
    [0] = (vector_t)(uintptr_t)__stack_top,
    [1] = Reset_Handler,
    [2] = NMI_Handler,
    [3] = HardFault_Handler,
    [4] = Default_Handler,  /* MemManage */
    [5] = Default_Handler,  /* BusFault */
    [6] = Default_Handler,  /* UsageFault */
    [11] = Default_Handler, /* SVCall */
    [12] = Default_Handler, /* DebugMonitor */
    [14] = Default_Handler, /* PendSV */
    [15] = SysTick_Handler,
    [16 + IRQN_FDCAN1_IT0] = FDCAN1_IT0_IRQHandler,
    [16 + IRQN_TIM2] = TIM2_IRQHandler,
    [16 + IRQN_USART2] = USART2_IRQHandler,
    [16 + IRQN_TIM6_DACUNDER] = TIM6_DAC_IRQHandler,
};

void Reset_Handler(void)
{
    SCB_CPACR |= AD_MSK(SCB_CPACR_FPU); /* CP10, CP11 full access */
    __asm volatile("dsb\n isb" ::: "memory");
    uint32_t n_data = (uint32_t)((uintptr_t)__data_end - (uintptr_t)__data_start) / 4u;
    uint32_t n_bss = (uint32_t)((uintptr_t)__bss_end - (uintptr_t)__bss_start) / 4u;
    for (uint32_t i = 0; i < n_data; i++)
        __data_start[i] = __data_load[i];
    for (uint32_t i = 0; i < n_bss; i++)
        __bss_start[i] = 0u;
    (void)main();
    for (;;) {
    }
}

void Default_Handler(void)
{
    __asm volatile("dsb" ::: "memory");
    SCB_AIRCR = AD_VAL(SCB_AIRCR_VECTKEY, SCB_AIRCR_VECTKEY_VALUE) | AD_MSK(SCB_AIRCR_SYSRESETREQ);
    for (;;) {
    }
}
