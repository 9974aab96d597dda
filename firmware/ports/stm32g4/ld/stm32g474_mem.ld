/* STM32G474xE: 512 KiB flash (dual bank, DBANK = 1 as shipped: 2 x 128 pages
 * of 2 KiB), 128 KiB SRAM (SRAM1 80 KiB + SRAM2 16 KiB + CCM SRAM 32 KiB,
 * contiguous from 0x20000000).
 *   0x08000000  8 KiB    bootloader (bank 1 pages 0..3)
 *   0x08002000  500 KiB  application area (image header at +0x200)
 *   0x0807F000  4 KiB    parameter store (bank 2 pages 126, 127)
 * RAM: the first 16 bytes are the bootloader mailbox. */
MEMORY
{
  BL_FLASH (rx)    : ORIGIN = 0x08000000, LENGTH = 8K
  APP_FLASH (rx)   : ORIGIN = 0x08002000, LENGTH = 500K
  PARAM_FLASH (r)  : ORIGIN = 0x0807F000, LENGTH = 4K
  MAILBOX (rw)     : ORIGIN = 0x20000000, LENGTH = 16
  RAM (rwx)        : ORIGIN = 0x20000010, LENGTH = 128K - 16
}
__flash_base = 0x08000000;
__flash_size = 512K;
__flash_page_size = 2K;
