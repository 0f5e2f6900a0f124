# tests/fuzz/fuzz.mk - libFuzzer harnesses (clang -fsanitize=fuzzer,address,undefined).
#
# Included by the top-level Makefile (after its `all:` rule, like server/server.mk), or
# used alone from the repository root: `make -f tests/fuzz/fuzz.mk fuzz`.
#
#   make fuzz FUZZ_SECONDS=N   builds every harness into $(BUILD)/fuzz/ and runs each for
#                              N seconds (default 30); fails if any harness finds a crash
#   make fuzz-build            builds the harnesses and the seed corpora only
#   make fuzz-regress          replays tests/fuzz/regress/<harness>/* once through each harness
#   make fuzz-deps             installs clang and its fuzzer runtime (Debian packages) if missing
#
# Core (and the few server) sources get their own instrumented object build under
# $(BUILD)/fuzz/obj/, never mixed with the normal objects. Per harness: seeds in
# $(BUILD)/fuzz/seeds/<h>/ (tests/fuzz/fuzz_seeds.c + tests/fixtures/mesh), the growing
# corpus in $(BUILD)/fuzz/corpus/<h>/, crash inputs in $(BUILD)/fuzz/crash/, logs in
# $(BUILD)/fuzz/log/. FUZZ_HARNESSES=... runs a subset, FUZZ_ARGS adds libFuzzer flags.

BUILD        ?= build
FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 30
FUZZ_ARGS    ?=
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_SAN     := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
FUZZ_CFLAGS  := -std=c11 -O1 -g -Wall -Wextra -D_DEFAULT_SOURCE -D_GNU_SOURCE -pthread $(FUZZ_SAN)

FUZZ_CORE_SRC := $(wildcard core/*.c)
FUZZ_CORE_OBJ := $(FUZZ_CORE_SRC:%.c=$(FUZZ_DIR)/obj/%.o)

FUZZ_CORE_HARNESSES := fuzz_obj fuzz_ply fuzz_stl fuzz_off fuzz_mesh_auto fuzz_bvh_read \
                       fuzz_parse_num fuzz_json_out

# The job-parameter parser of the daemon, when it exists (needs cJSON).
FUZZ_SRV_SRC  := $(wildcard server/job_params.c server/json_util.c server/util.c)
FUZZ_SRV_OBJ  := $(FUZZ_SRV_SRC:%.c=$(FUZZ_DIR)/obj/%.o)
FUZZ_CJSON_CFLAGS = $(shell pkg-config --cflags libcjson 2>/dev/null || echo -I/usr/include/cjson)
FUZZ_CJSON_LIBS   = $(shell pkg-config --libs libcjson 2>/dev/null || echo -lcjson)
ifneq ($(wildcard server/job_params.c),)
FUZZ_SRV_HARNESSES := fuzz_job_params
endif

# Debian packages the harnesses need (clang 14 is the Debian 12 default).
FUZZ_DEBS := clang libclang-rt-14-dev $(if $(FUZZ_SRV_HARNESSES),libcjson-dev)

FUZZ_ALL       := $(FUZZ_CORE_HARNESSES) $(FUZZ_SRV_HARNESSES)
FUZZ_HARNESSES ?= $(FUZZ_ALL)
FUZZ_BINS      := $(FUZZ_ALL:%=$(FUZZ_DIR)/%)

.PHONY: fuzz fuzz-build fuzz-regress fuzz-seeds fuzz-deps

fuzz: fuzz-build
	@FUZZ_DIR=$(FUZZ_DIR) FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_ARGS="$(FUZZ_ARGS)" \
	    sh tests/fuzz/run.sh $(FUZZ_HARNESSES)

fuzz-build: $(FUZZ_BINS) fuzz-seeds

fuzz-regress: $(FUZZ_BINS)
	@FUZZ_DIR=$(FUZZ_DIR) FUZZ_REGRESS_ONLY=1 sh tests/fuzz/run.sh $(FUZZ_HARNESSES)

# Installs missing packages when root (as the top-level `deps`); otherwise says what to run.
fuzz-deps:
	@command -v dpkg >/dev/null 2>&1 || exit 0; missing=""; \
	for p in $(FUZZ_DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	[ -z "$$missing" ] && exit 0; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "fuzz-deps: installing$$missing"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get install -y --no-install-recommends $$missing || \
	  { apt-get update && apt-get install -y --no-install-recommends $$missing; }; \
	else \
	  echo "fuzz-deps: missing Debian packages:$$missing"; \
	  echo "fuzz-deps: run: sudo apt-get install -y$$missing"; exit 1; \
	fi

# Seeds are regenerated when the generator or a fixture changes.
fuzz-seeds: $(FUZZ_DIR)/seeds/.stamp

$(FUZZ_DIR)/seeds/.stamp: $(FUZZ_DIR)/fuzz_seeds $(wildcard tests/fixtures/mesh/*)
	rm -rf $(FUZZ_DIR)/seeds
	$(FUZZ_DIR)/fuzz_seeds $(FUZZ_DIR)/seeds $(wildcard tests/fixtures/mesh/*)
	@touch $@

$(FUZZ_DIR)/obj/core/%.o: core/%.c | fuzz-deps
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -MMD -MP -c $< -o $@

$(FUZZ_DIR)/obj/server/%.o: server/%.c | fuzz-deps
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link $(FUZZ_CJSON_CFLAGS) -Icore -Iserver \
	    -MMD -MP -c $< -o $@

$(FUZZ_DIR)/obj/tests/fuzz/%.o: tests/fuzz/%.c | fuzz-deps
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link -Icore -Itests/fuzz -MMD -MP \
	    -c $< -o $@

$(FUZZ_DIR)/obj/tests/fuzz/fuzz_job_params.o: tests/fuzz/fuzz_job_params.c | fuzz-deps
	@mkdir -p $(@D)
	$(FUZZ_CC) $(FUZZ_CFLAGS) -fsanitize=fuzzer-no-link $(FUZZ_CJSON_CFLAGS) -Icore -Iserver \
	    -MMD -MP -c $< -o $@

$(FUZZ_CORE_HARNESSES:%=$(FUZZ_DIR)/%): $(FUZZ_DIR)/%: $(FUZZ_DIR)/obj/tests/fuzz/%.o \
		$(FUZZ_CORE_OBJ)
	$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $^ -lm -pthread

$(FUZZ_DIR)/fuzz_job_params: $(FUZZ_DIR)/obj/tests/fuzz/fuzz_job_params.o $(FUZZ_SRV_OBJ) \
		$(FUZZ_CORE_OBJ)
	$(FUZZ_CC) $(FUZZ_SAN) -fsanitize=fuzzer -o $@ $^ $(FUZZ_CJSON_LIBS) -lm -pthread

# The seed generator: an ordinary program (ASan, no fuzzer main) over the same objects.
$(FUZZ_DIR)/fuzz_seeds: $(FUZZ_DIR)/obj/tests/fuzz/fuzz_seeds.o $(FUZZ_CORE_OBJ)
	$(FUZZ_CC) $(FUZZ_SAN) -o $@ $^ -lm -pthread

ifeq ($(filter fuzz%,$(MAKECMDGOALS)),$(MAKECMDGOALS))
ifneq ($(MAKECMDGOALS),)
-include $(shell find $(FUZZ_DIR)/obj -name '*.d' 2>/dev/null)
endif
endif
