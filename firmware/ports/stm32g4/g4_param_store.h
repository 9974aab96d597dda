/* g4_param_store.h: the core's parameter image in the flash parameter area
 * (ad_port_storage_read / ad_port_storage_write); see g4_param_store.c. */
#ifndef G4_PARAM_STORE_H
#define G4_PARAM_STORE_H

#include <stddef.h>
#include <stdint.h>

#include "ad_port.h"

int g4_param_read(uint32_t offset, void *buf, size_t len);
int g4_param_write(const void *buf, size_t len);

#endif
