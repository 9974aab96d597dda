INCLUDE stm32g474_mem.ld
REGION_ALIAS("FLASH", APP_FLASH);
INCLUDE sections.ld
/* The application must fit its area. */
ASSERT(__image_end <= ORIGIN(APP_FLASH) + LENGTH(APP_FLASH), "application larger than its flash area")
