# protocol/: the DBC is the single definition of every CAN message; the C
# pack/unpack comes from cantools, the ids/params tables from gen_tables.py.
PROTO_DBC := protocol/acceldrive_v1.dbc
PROTO_PARAMS := protocol/params.toml
PROTO_GEN := protocol/generated
PROTO_GEN_FILES := $(PROTO_GEN)/acceldrive_v1.c $(PROTO_GEN)/acceldrive_v1.h \
  $(PROTO_GEN)/acceldrive_v1_tables.h $(PROTO_GEN)/acceldrive_v1_tables.c
# Objects every C consumer links: generated pack/unpack, tables, E2E and codecs.
PROTO_C_SRC := $(PROTO_GEN)/acceldrive_v1.c $(PROTO_GEN)/acceldrive_v1_tables.c protocol/c/ad_protocol.c
PROTO_C_INC := -Iprotocol/generated -Iprotocol/c
# cantools' unused range helpers pass float to a double parameter; they are
# dropped by --gc-sections in target images (checked on the disassembly).
PROTO_GEN_CFLAGS := -Wno-double-promotion

.PHONY: protocol protocol-check
protocol: setup
	@rm -rf $(BUILD)/protogen && mkdir -p $(BUILD)/protogen
	@$(VENV)/bin/cantools generate_c_source --use-float --use-round -o $(PROTO_GEN) $(PROTO_DBC) >/dev/null
	@$(PY) protocol/gen_tables.py $(PROTO_DBC) $(PROTO_PARAMS) $(PROTO_GEN)
	@echo "protocol: regenerated $(PROTO_GEN_FILES)"

# Fails when a generated file differs from what the DBC and params.toml give.
protocol-check: setup
	@rm -rf $(BUILD)/protogen && mkdir -p $(BUILD)/protogen
	@$(VENV)/bin/cantools generate_c_source --use-float --use-round -o $(BUILD)/protogen $(PROTO_DBC) >/dev/null
	@$(PY) protocol/gen_tables.py $(PROTO_DBC) $(PROTO_PARAMS) $(BUILD)/protogen
	@for f in $(notdir $(PROTO_GEN_FILES)); do \
	  cmp -s $(BUILD)/protogen/$$f $(PROTO_GEN)/$$f || { echo "protocol-check: $(PROTO_GEN)/$$f is stale; run 'make protocol'"; exit 1; }; done
	@echo "protocol-check: generated files are up to date"
CHECK_TARGETS += protocol-check

# The shared vectors compiled into the C tests (no file system on the target).
$(BUILD)/tests/v1_vectors.h: protocol/vectors/v1.vec protocol/vectors_to_c.py
	@mkdir -p $(dir $@)
	@python3 protocol/vectors_to_c.py $< $@

.PHONY: vectors
vectors: setup
	@$(PY) protocol/make_vectors.py

$(BUILD)/tests/test_protocol: tests/protocol/test_protocol.c $(PROTO_C_SRC) protocol/c/ad_protocol.h tests/c/ad_test.h $(BUILD)/tests/v1_vectors.h
	@mkdir -p $(dir $@)
	$(CC) $(CSTD) -O2 -g $(CWARN) $(PROTO_C_INC) -Itests/c -c $(PROTO_GEN)/acceldrive_v1.c $(PROTO_GEN_CFLAGS) -o $(BUILD)/tests/acceldrive_v1.o
	$(CC) $(CSTD) -O2 -g $(CWARN) $(PROTO_C_INC) -Itests/c -I$(BUILD)/tests tests/protocol/test_protocol.c $(PROTO_GEN)/acceldrive_v1_tables.c protocol/c/ad_protocol.c $(BUILD)/tests/acceldrive_v1.o -lm -o $@
C_TEST_BINS += $(BUILD)/tests/test_protocol
