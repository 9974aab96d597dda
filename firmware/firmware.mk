# firmware/: the portable drive core (firmware/core), its host port as a shared
# library for the simulator and tools, the core's C unit tests and benchmarks.
#
# For other ports (firmware/ports/stm32g4): FW_CORE_SRCS + PROTO_C_SRC is the
# whole core; FW_CORE_TEST_SRCS are the unit-test mains (one executable each,
# portable: printf only, no file I/O, no malloc), each linked with
# FW_TEST_SUPPORT_SRCS (a fake ad_port implementation) and the core.
FW_CORE_DIR := firmware/core
FW_CORE_SRCS := $(FW_CORE_DIR)/enc.c $(FW_CORE_DIR)/vel.c $(FW_CORE_DIR)/lpf.c \
  $(FW_CORE_DIR)/dob.c $(FW_CORE_DIR)/drv.c
FW_CORE_HDRS := $(wildcard $(FW_CORE_DIR)/*.h)
FW_CORE_INC := -I$(FW_CORE_DIR) $(PROTO_C_INC)
FW_CORE_TEST_SRCS := tests/firmware/test_enc.c tests/firmware/test_vel.c \
  tests/firmware/test_dob.c tests/firmware/test_drv.c
FW_TEST_SUPPORT_SRCS := tests/firmware/fake_port.c
FW_TEST_HDRS := tests/c/ad_test.h tests/firmware/fake_port.h

FW_BUILD := $(BUILD)/firmware
FW_HOST_LIB := $(BUILD)/libacceldrive_host.so
FW_HOST_SRCS := firmware/ports/host/ad_host.c

# Generated pack/unpack needs its own flags (see protocol.mk).
$(FW_BUILD)/acceldrive_v1.o: protocol/generated/acceldrive_v1.c protocol/generated/acceldrive_v1.h
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(PROTO_GEN_CFLAGS) $(PROTO_C_INC) -c $< -o $@

FW_PROTO_OTHER_SRCS := $(filter-out protocol/generated/acceldrive_v1.c,$(PROTO_C_SRC))
FW_LINK_SRCS := $(FW_CORE_SRCS) $(FW_PROTO_OTHER_SRCS)

$(FW_HOST_LIB): $(FW_HOST_SRCS) firmware/ports/host/ad_host.h $(FW_LINK_SRCS) $(FW_CORE_HDRS) \
    protocol/c/ad_protocol.h protocol/generated/acceldrive_v1_tables.h $(FW_BUILD)/acceldrive_v1.o
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) -shared $(FW_CORE_INC) -Ifirmware/ports/host $(FW_HOST_SRCS) $(FW_LINK_SRCS) \
	  $(FW_BUILD)/acceldrive_v1.o -lm -o $@

# One test executable per test main.
FW_TEST_BINS := $(patsubst tests/firmware/%.c,$(BUILD)/tests/firmware/%,$(FW_CORE_TEST_SRCS))
$(BUILD)/tests/firmware/%: tests/firmware/%.c $(FW_TEST_SUPPORT_SRCS) $(FW_TEST_HDRS) $(FW_LINK_SRCS) \
    $(FW_CORE_HDRS) $(FW_BUILD)/acceldrive_v1.o
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(FW_CORE_INC) -Itests/c -Itests/firmware $< $(FW_TEST_SUPPORT_SRCS) \
	  $(FW_LINK_SRCS) $(FW_BUILD)/acceldrive_v1.o -lm -o $@

# Fast-tick cost: a drive stepped through a scenario under callgrind.
FW_BENCH_TICK := $(BUILD)/bench/bench_firmware_fast_tick
$(FW_BENCH_TICK): tests/bench/bench_firmware_fast_tick.c $(FW_TEST_SUPPORT_SRCS) $(FW_LINK_SRCS) $(FW_CORE_HDRS) \
    $(FW_BUILD)/acceldrive_v1.o
	@mkdir -p $(dir $@)
	$(CC) $(HOST_CFLAGS) $(FW_CORE_INC) -Itests/c -Itests/firmware $< $(FW_TEST_SUPPORT_SRCS) \
	  $(FW_LINK_SRCS) $(FW_BUILD)/acceldrive_v1.o -lm -o $@

.PHONY: firmware firmware-host bench-firmware-table54 bench-firmware-estimators bench-firmware-tick \
  bench-firmware-closed-loop
firmware firmware-host: $(FW_HOST_LIB)

bench-firmware-table54: $(FW_HOST_LIB)
	@$(PY) tests/bench/bench_firmware_table54.py
bench-firmware-estimators: $(FW_HOST_LIB)
	@$(PY) tests/bench/bench_firmware_estimators.py
bench-firmware-closed-loop: $(FW_HOST_LIB)
	@$(PY) tests/bench/bench_firmware_closed_loop.py
bench-firmware-tick: $(FW_BENCH_TICK)
	@$(PY) tests/bench/bench_firmware_tick.py $(FW_BENCH_TICK)

BUILD_ALL += $(FW_HOST_LIB)
C_TEST_BINS += $(FW_TEST_BINS)
BENCH_TARGETS += bench-firmware-table54 bench-firmware-estimators bench-firmware-closed-loop bench-firmware-tick

# Static analysis of the core and the host port (cppcheck is a setup package).
.PHONY: firmware-cppcheck
firmware-cppcheck:
	@cppcheck --quiet --enable=warning,style,performance,portability --std=c11 --error-exitcode=1 \
	  $(FW_CORE_INC) -Ifirmware/ports/host $(FW_CORE_SRCS) $(FW_HOST_SRCS)
	@echo "firmware-cppcheck: no findings in firmware/core and firmware/ports/host"
CHECK_TARGETS += firmware-cppcheck
