/* g4_flash.h: STM32G4 flash erase and double-word programming (RM0440 3.3).
 *
 * Every operation is refused (-1, nothing touched) unless the whole physical
 * page (erase) or double word (program) lies inside the window set with
 * g4_flash_set_window: the bootloader opens the application area only, the
 * application the parameter store only. Called from the main loop only. */
#ifndef G4_FLASH_H
#define G4_FLASH_H

#include <stdint.h>

void g4_flash_set_window(uint32_t start, uint32_t end);
/* Physical erase unit at addr: 2 KiB (G431; G474 dual bank), 4 KiB (G474 single bank). */
uint32_t g4_flash_page_size(void);
/* Erases the physical page containing addr (addr must be its first byte). */
int g4_flash_erase_page(uint32_t addr);
/* Programs 8 bytes at addr (8-byte aligned, erased). */
int g4_flash_program_dword(uint32_t addr, const uint8_t bytes[8]);
/* Copies len bytes of flash at addr (any address; reads are not windowed). */
void g4_flash_read(uint32_t addr, void *buf, uint32_t len);
/* Counters for the console and tests. */
extern uint32_t g4_flash_refused, g4_flash_errors;

#endif
