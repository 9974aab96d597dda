INCLUDE stm32g474_mem.ld
REGION_ALIAS("FLASH", BL_FLASH);
INCLUDE sections.ld
/* The bootloader must fit its 8 KiB. */
ASSERT(__image_end <= ORIGIN(BL_FLASH) + LENGTH(BL_FLASH), "bootloader larger than 8 KiB")
