# tests/stm32g4/qemu.mk (included by firmware/ports/stm32g4/stm32g4.mk): the
# core's unit tests, the protocol C test and the bootloader/CAN-timing tests
# built for the Cortex-M4F (hard float, the images' flags) and run on QEMU
# mps2-an386 with semihosting. Each test gets a wrapper in C_TEST_BINS, so
# `make c-tests` / `make test` run them and fail on a failed test.
G4_QEMU_DIR := $(BUILD)/tests/stm32g4/qemu
G4_QEMU_SUPPORT := $(G4_TESTS)/qemu/qemu_startup.c
G4_QEMU_LD := $(G4_TESTS)/qemu/mps2_an386.ld
ARM_TEST_CFLAGS := $(CSTD) -O2 -g $(CWARN) $(ARM_ARCH) -ffunction-sections -fdata-sections -fno-math-errno
ARM_TEST_LDFLAGS := $(ARM_ARCH) -nostartfiles --specs=rdimon.specs -Wl,--gc-sections -Wl,--no-warn-rwx-segments \
  -T $(G4_QEMU_LD)

$(G4_QEMU_DIR)/acceldrive_v1.o: protocol/generated/acceldrive_v1.c protocol/generated/acceldrive_v1.h
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_TEST_CFLAGS) $(PROTO_GEN_CFLAGS) $(PROTO_C_INC) -c $< -o $@

# $(1) name, $(2) sources, $(3) extra flags, $(4) extra prerequisites
define G4_QEMU_TEST
$(G4_QEMU_DIR)/$(1).elf: $(2) $(G4_QEMU_SUPPORT) $(G4_QEMU_LD) $(G4_QEMU_DIR)/acceldrive_v1.o tests/c/ad_test.h $(4)
	@mkdir -p $$(dir $$@)
	$(ARM_CC) $(ARM_TEST_CFLAGS) $(3) -Itests/c $(PROTO_C_INC) $(2) $(G4_QEMU_SUPPORT) \
	  $(G4_QEMU_DIR)/acceldrive_v1.o $(ARM_TEST_LDFLAGS) -lm -o $$@
$(G4_QEMU_DIR)/$(1): $(G4_QEMU_DIR)/$(1).elf $(G4_TESTS)/qemu/run_qemu.sh
	@printf '#!/bin/sh\nexec %s %s\n' "$(ROOT)/$(G4_TESTS)/qemu/run_qemu.sh" "$$<" > $$@
	@chmod +x $$@
G4_QEMU_BINS += $(G4_QEMU_DIR)/$(1)
endef
G4_QEMU_BINS :=
# The core's tests print uint32_t with PRIu32 (unsigned long on arm-none-eabi):
# they build with the same -Werror flags as on the host.
G4_PROTO_OTHER := $(filter-out protocol/generated/acceldrive_v1.c,$(PROTO_C_SRC))
$(foreach t,$(FW_CORE_TEST_SRCS),$(eval $(call G4_QEMU_TEST,$(basename $(notdir $(t))),\
  $(t) $(FW_TEST_SUPPORT_SRCS) $(FW_CORE_SRCS) $(G4_PROTO_OTHER),$(FW_CORE_INC) -Itests/firmware,\
  $(FW_CORE_HDRS) $(FW_TEST_HDRS))))
# The drive at the images' core sizes (G4_CORE_SIZES, stm32g4.mk): parameter
# capacity answered with OutOfRange above VEL_RING_LEN, the rest unchanged.
$(eval $(call G4_QEMU_TEST,test_drv_g4sizes,tests/firmware/test_drv.c $(FW_TEST_SUPPORT_SRCS) $(FW_CORE_SRCS) \
  $(G4_PROTO_OTHER),$(FW_CORE_INC) -Itests/firmware $(G4_CORE_SIZES),$(FW_CORE_HDRS) $(FW_TEST_HDRS)))
$(eval $(call G4_QEMU_TEST,test_protocol,tests/protocol/test_protocol.c $(G4_PROTO_OTHER),\
  -I$(BUILD)/tests,$(BUILD)/tests/v1_vectors.h protocol/c/ad_protocol.h))
$(eval $(call G4_QEMU_TEST,test_bl_core,$(G4_TESTS)/test_bl_core.c $(BL_DIR)/bl_core.c,-I$(BL_DIR),\
  $(BL_DIR)/bl_core.h))
$(eval $(call G4_QEMU_TEST,test_g4_can_timing,$(G4_TESTS)/test_g4_can_timing.c $(G4_DIR)/g4_can_timing.c,\
  -I$(G4_DIR),$(G4_DIR)/g4_can_timing.h))

C_TEST_BINS += $(G4_QEMU_BINS)
.PHONY: stm32g4-qemu-tests
stm32g4-qemu-tests: $(G4_QEMU_BINS)
	@set -e; for t in $(G4_QEMU_BINS); do $$t; done

# ---- benchmark: fast-tick instructions on the Cortex-M4F (QEMU) and the host (callgrind), sizes
G4_BENCH_SRCS := tests/bench/bench_stm32g4_tick.c $(FW_TEST_SUPPORT_SRCS) $(FW_CORE_SRCS) $(G4_PROTO_OTHER)
$(G4_QEMU_DIR)/bench_stm32g4_tick.elf: $(G4_BENCH_SRCS) $(FW_CORE_HDRS) $(G4_QEMU_SUPPORT) $(G4_QEMU_LD) \
    $(G4_BUILD)/acceldrive_v1.o
	@mkdir -p $(dir $@)
	$(ARM_CC) $(ARM_CFLAGS) $(G4_CORE_SIZES) $(FW_CORE_INC) -Itests/c -Itests/firmware $(G4_BENCH_SRCS) \
	  $(G4_QEMU_SUPPORT) $(G4_BUILD)/acceldrive_v1.o $(ARM_TEST_LDFLAGS) -lm -o $@
$(BUILD)/bench/bench_stm32g4_tick: $(G4_BENCH_SRCS) $(FW_CORE_HDRS) $(FW_BUILD)/acceldrive_v1.o
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(FW_CORE_INC) -Itests/c -Itests/firmware $(G4_BENCH_SRCS) $(FW_BUILD)/acceldrive_v1.o \
	  -lm -o $@
.PHONY: bench-stm32g4
bench-stm32g4: $(G4_QEMU_DIR)/bench_stm32g4_tick.elf $(BUILD)/bench/bench_stm32g4_tick $(G4_IMAGES)
	@$(PY) tests/bench/bench_stm32g4.py $(G4_QEMU_DIR)/bench_stm32g4_tick.elf $(ARM_PREFIX)nm \
	  $(BUILD)/bench/bench_stm32g4_tick $(ARM_PREFIX) $(G4_BUILD) $(G4_CHIPS)
BENCH_TARGETS += bench-stm32g4
