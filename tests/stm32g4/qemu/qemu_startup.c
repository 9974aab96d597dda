/* qemu_startup.c: reset handler for test images on QEMU mps2-an386 (Cortex-M4F).
 * Enables the FPU, initialises .data/.bss, opens the semihosting console
 * (newlib rdimon), runs main() and reports its return value as the exit code
 * through SYS_EXIT_EXTENDED (plain SYS_EXIT only carries 0 or 1). Faults exit
 * with code 99 so a crashing test fails instead of hanging. */
#include <stdint.h>

extern uint32_t __data_start, __data_end, __data_load, __bss_start, __bss_end, __stack_top;
int main(void);
void initialise_monitor_handles(void);
void Reset_Handler(void);
void Fault_Handler(void);
__attribute__((noreturn)) void qemu_exit(int code);

#define CPACR (*(volatile uint32_t *)0xE000ED88u)

__attribute__((section(".isr_vector"), used)) const void *const qemu_vectors[16] = {
    &__stack_top, Reset_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler, Fault_Handler,
};

static int semihost(int op, void *arg)
{
    register int r0 __asm__("r0") = op;
    register void *r1 __asm__("r1") = arg;
    __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

void qemu_exit(int code)
{
    uint32_t block[2] = {0x20026u, (uint32_t)code}; /* ADP_Stopped_ApplicationExit, status */
    for (;;)
        (void)semihost(0x20, block);                /* SYS_EXIT_EXTENDED */
}

void Fault_Handler(void)
{
    qemu_exit(99);
}

void Reset_Handler(void)
{
    CPACR |= 0xFu << 20;
    __asm volatile("dsb\n isb" ::: "memory");
    uint32_t *src = &__data_load;
    for (uint32_t *dst = &__data_start; dst < &__data_end;)
        *dst++ = *src++;
    for (uint32_t *dst = &__bss_start; dst < &__bss_end;)
        *dst++ = 0u;
    initialise_monitor_handles();
    qemu_exit(main());
}
