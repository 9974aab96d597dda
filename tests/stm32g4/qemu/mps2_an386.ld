/* Cortex-M4F test images for QEMU's mps2-an386 (code SSRAM at 0x00000000,
 * data SSRAM at 0x20000000): core and bootloader unit tests, tick benchmark. */
ENTRY(Reset_Handler)
MEMORY
{
  CODE (rx) : ORIGIN = 0x00000000, LENGTH = 4M
  RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 1M
}
SECTIONS
{
  .isr_vector : { KEEP(*(.isr_vector)) } > CODE
  .text : { *(.text .text.*) *(.rodata .rodata.*) . = ALIGN(4); } > CODE
  .init_array : { __init_array_start = .; KEEP(*(.init_array*)) __init_array_end = .; } > CODE
  .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > CODE
  .data : { . = ALIGN(4); __data_start = .; *(.data .data.*) . = ALIGN(4); __data_end = .; } > RAM AT > CODE
  __data_load = LOADADDR(.data);
  .bss (NOLOAD) : { . = ALIGN(4); __bss_start = .; *(.bss .bss.* COMMON) . = ALIGN(8); __bss_end = .; } > RAM
  end = .;
  __end__ = .;
  __stack_top = ORIGIN(RAM) + LENGTH(RAM);
  __HeapLimit = __stack_top - 64K;
}
