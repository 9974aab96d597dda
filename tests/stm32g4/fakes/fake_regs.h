/* fake_regs.h: a fake register and flash address space for host tests of the
 * STM32G4 drivers (passed with -include before stm32g4_regs.h). Each access
 * AD_REG(base, offset) lands in a static array covering the APB/AHB1
 * peripherals (0x40000000..0x4002FFFF, FDCAN message RAM included) or the
 * flash (0x08000000..0x0807FFFF); any other address aborts the test. The
 * fake is plain memory: no hardware side effects (tests set status bits). */
#ifndef FAKE_REGS_H
#define FAKE_REGS_H

#include <stdint.h>

volatile uint32_t *fake_reg(uintptr_t addr);
void fake_regs_clear(void);
#define AD_REG(base, ofs) (*fake_reg((uintptr_t)(base) + (uintptr_t)(ofs)))

#endif
