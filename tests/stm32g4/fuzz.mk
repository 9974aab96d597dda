# tests/stm32g4/fuzz.mk (included by firmware/ports/stm32g4/stm32g4.mk):
# libFuzzer + AddressSanitizer + UndefinedBehaviorSanitizer harnesses for the
# core's frame handler, its parameter service and the bootloader's command
# handler. `make test` runs each for G4_FUZZ_SHORT_S seconds; `make bench`
# runs the core's two harnesses for 5 M executions each (10 M on the core)
# and the bootloader's for 2 M. A finding (crash, sanitizer
# report, invariant) fails the target and leaves the input in build/fuzz/.
G4_FUZZ_DIR := $(BUILD)/fuzz
G4_FUZZ_CC := clang
G4_FUZZ_CFLAGS := $(CSTD) -g -O1 -Wall -Wextra -fsanitize=fuzzer,address,undefined \
  -fno-sanitize-recover=undefined -fno-omit-frame-pointer
G4_FUZZ_SHORT_S := 8
# Inputs up to 512 bytes: 30 to 100 frames or parameter records per run, enough
# to reach every state; longer inputs only slow the search down.
G4_FUZZ_MAX_LEN := 512
G4_FUZZERS := $(G4_FUZZ_DIR)/fuzz_drv_frames $(G4_FUZZ_DIR)/fuzz_params $(G4_FUZZ_DIR)/fuzz_bl

$(G4_FUZZ_DIR)/acceldrive_v1.o: protocol/generated/acceldrive_v1.c protocol/generated/acceldrive_v1.h
	@mkdir -p $(dir $@)
	$(G4_FUZZ_CC) $(G4_FUZZ_CFLAGS:-fsanitize=fuzzer,%=-fsanitize=fuzzer-no-link,%) $(PROTO_GEN_CFLAGS) \
	  $(PROTO_C_INC) -c $< -o $@

$(G4_FUZZ_DIR)/fuzz_drv_frames $(G4_FUZZ_DIR)/fuzz_params: $(G4_FUZZ_DIR)/%: $(G4_TESTS)/fuzz/%.c \
    $(G4_TESTS)/fuzz/fuzz_common.h $(FW_CORE_SRCS) $(FW_CORE_HDRS) $(FW_TEST_SUPPORT_SRCS) $(FW_TEST_HDRS) \
    $(G4_FUZZ_DIR)/acceldrive_v1.o
	$(G4_FUZZ_CC) $(G4_FUZZ_CFLAGS) $(FW_CORE_INC) -Itests/firmware -I$(G4_TESTS)/fuzz $< \
	  $(FW_CORE_SRCS) $(FW_TEST_SUPPORT_SRCS) $(filter-out protocol/generated/acceldrive_v1.c,$(PROTO_C_SRC)) \
	  $(G4_FUZZ_DIR)/acceldrive_v1.o -lm -o $@

$(G4_FUZZ_DIR)/fuzz_bl: $(G4_TESTS)/fuzz/fuzz_bl.c $(BL_DIR)/bl_core.c $(BL_DIR)/bl_core.h $(G4_FUZZ_DIR)/acceldrive_v1.o
	$(G4_FUZZ_CC) $(G4_FUZZ_CFLAGS) -I$(BL_DIR) $(PROTO_C_INC) $< $(BL_DIR)/bl_core.c \
	  $(G4_FUZZ_DIR)/acceldrive_v1.o -o $@

# $(1) = extra libFuzzer flags, $(2) = harnesses. Corpus kept in build/fuzz/corpus-NAME.
define G4_FUZZ_RUN
@set -e; for f in $(2); do n=$$(basename $$f); mkdir -p $(G4_FUZZ_DIR)/corpus-$$n; \
  $$f $(1) -artifact_prefix=$(G4_FUZZ_DIR)/$$n- -print_final_stats=1 $(G4_FUZZ_DIR)/corpus-$$n \
    >$(G4_FUZZ_DIR)/$$n.log 2>&1 || { echo "fuzz: $$n FAILED, see $(G4_FUZZ_DIR)/$$n.log"; tail -30 $(G4_FUZZ_DIR)/$$n.log; exit 1; }; \
  printf 'fuzz: %-16s %10s executions, %6s exec/s, %5s corpus inputs, no findings\n' $$n \
    "$$(awk '/stat::number_of_executed_units/{v=$$2} END{print v}' $(G4_FUZZ_DIR)/$$n.log)" \
    "$$(awk '/stat::average_exec_per_sec/{v=$$2} END{print v}' $(G4_FUZZ_DIR)/$$n.log)" \
    "$$(ls $(G4_FUZZ_DIR)/corpus-$$n | wc -l)"; done
endef

.PHONY: stm32g4-fuzz-short bench-stm32g4-fuzz
stm32g4-fuzz-short: $(G4_FUZZERS)
	$(call G4_FUZZ_RUN,-max_total_time=$(G4_FUZZ_SHORT_S) -max_len=$(G4_FUZZ_MAX_LEN) -timeout=10,$(G4_FUZZERS))
CHECK_TARGETS += stm32g4-fuzz-short

# The two core harnesses run side by side (2 cores, about 4 minutes), then the bootloader's.
bench-stm32g4-fuzz: $(G4_FUZZERS)
	@echo "fuzz (libFuzzer, ASan + UBSan): 5 M executions per core harness (10 M on the core), 2 M for the bootloader"
	@$(MAKE) --no-print-directory -j2 g4-fuzz-bench-fuzz_drv_frames g4-fuzz-bench-fuzz_params
	$(call G4_FUZZ_RUN,-runs=2000000 -max_len=$(G4_FUZZ_MAX_LEN) -timeout=10,$(G4_FUZZ_DIR)/fuzz_bl)
# (explicit rules: make applies no pattern rule to a .PHONY target)
define G4_FUZZ_BENCH_ONE
.PHONY: g4-fuzz-bench-$(1)
g4-fuzz-bench-$(1): $(G4_FUZZ_DIR)/$(1)
	$$(call G4_FUZZ_RUN,-runs=5000000 -max_len=$(G4_FUZZ_MAX_LEN) -timeout=10,$(G4_FUZZ_DIR)/$(1))
endef
$(foreach h,fuzz_drv_frames fuzz_params,$(eval $(call G4_FUZZ_BENCH_ONE,$(h))))
BENCH_TARGETS += bench-stm32g4-fuzz
