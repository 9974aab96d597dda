/* STM32G431xB: 128 KiB flash (64 pages of 2 KiB, one bank), 32 KiB SRAM
 * (SRAM1 16 KiB + SRAM2 6 KiB + CCM SRAM 10 KiB, contiguous from 0x20000000).
 * Flash map shared by the bootloader and the application:
 *   0x08000000  8 KiB    bootloader (pages 0..3)
 *   0x08002000  116 KiB  application area (image header at +0x200)
 *   0x0801F000  4 KiB    parameter store, two 2 KiB pages (ping-pong)
 * RAM: the first 16 bytes are the bootloader mailbox (not initialised by
 * either image, survives a software reset). */
MEMORY
{
  BL_FLASH (rx)    : ORIGIN = 0x08000000, LENGTH = 8K
  APP_FLASH (rx)   : ORIGIN = 0x08002000, LENGTH = 116K
  PARAM_FLASH (r)  : ORIGIN = 0x0801F000, LENGTH = 4K
  MAILBOX (rw)     : ORIGIN = 0x20000000, LENGTH = 16
  RAM (rwx)        : ORIGIN = 0x20000010, LENGTH = 32K - 16
}
__flash_base = 0x08000000;
__flash_size = 128K;
__flash_page_size = 2K;
