# bvhopt - see README.md. `make` builds, `make test` runs the suite,
# `make asan` runs it under ASan+UBSan, `make tsan` the optimizer's tests under
# ThreadSanitizer, `make fuzz` the fuzz harnesses, `make bench`
# the evaluation report; `make run` starts the daemon on 127.0.0.1:8080 with its
# data in ./var (server/server.mk; without server/ it runs a demo job).

CC      ?= cc
OPT     ?= -O2 -g
CFLAGS  := -std=c11 $(OPT) -Wall -Wextra -D_DEFAULT_SOURCE -D_GNU_SOURCE -pthread $(EXTRA_CFLAGS)
LDLIBS  := -lm -pthread
SANITIZE ?= 0
ifeq ($(SANITIZE),1)
BUILD   ?= build-asan
CFLAGS  += -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
LDFLAGS += -fsanitize=address,undefined
else ifeq ($(SANITIZE),thread)
BUILD   ?= build-tsan
CFLAGS  += -fsanitize=thread -fno-omit-frame-pointer
LDFLAGS += -fsanitize=thread
else
BUILD   ?= build
endif
ifeq ($(NATIVE),1)
CFLAGS  += -march=native
endif

# Debian packages the project needs to build and run (DEBS, with the
# pkg-config names that prove them), and those only the tests need
# (TEST_DEBS: servers, tools, the browser): `make run` installs the first,
# `make test` / `make asan` both (check-deps below).
DEBS    := pkg-config libpng-dev zlib1g-dev
TEST_DEBS :=
PCS     := libpng

CORE_SRC   := $(wildcard core/*.c)
CORE_OBJ   := $(CORE_SRC:%.c=$(BUILD)/%.o)
CLIENT_SRC := $(wildcard client/*.c)
CLIENT_OBJ := $(CLIENT_SRC:%.c=$(BUILD)/%.o)
TEST_SRC   := $(wildcard tests/test_*.c)
TEST_BIN   := $(TEST_SRC:tests/%.c=$(BUILD)/tests/%)
TESTLIB_OBJ := $(BUILD)/tests/testlib.o

PNG_CFLAGS = $(shell pkg-config --cflags libpng 2>/dev/null)
PNG_LIBS   = $(shell pkg-config --libs libpng 2>/dev/null || echo -lpng)

LIB := $(BUILD)/libbvhcore.a

# core's public headers (all but *_internal.h), copied to $(BUILD)/include: the
# only core headers client/ and server/ are compiled against, so neither can
# include an internal one (tests/test_layering.sh checks).
CORE_PUBLIC_H := $(filter-out %_internal.h,$(wildcard core/*.h))
PUBLIC_INC    := $(CORE_PUBLIC_H:core/%=$(BUILD)/include/%)

.PHONY: all test asan tsan tsan-run run deps check-deps clean
all: check-deps $(LIB) $(BUILD)/bvhopt

$(PUBLIC_INC): $(BUILD)/include/%.h: core/%.h
	@mkdir -p $(@D)
	cp $< $@

# The daemon's rules (server/server.mk) and the benchmark's (tests/bench/bench.mk)
# add their targets, Debian packages (DEBS) and pkg-config names (PCS).
-include server/server.mk
-include client/remote.mk
-include tests/bench/bench.mk
-include tests/fuzz/fuzz.mk

$(LIB): $(CORE_OBJ)
	@mkdir -p $(@D)
	$(AR) rcs $@ $^

$(BUILD)/core/%.o: core/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -MMD -MP -c $< -o $@

$(BUILD)/client/%.o: client/%.c | $(PUBLIC_INC)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(PNG_CFLAGS) $(CLIENT_CFLAGS) -I$(BUILD)/include -MMD -MP -c $< -o $@

$(BUILD)/bvhopt: $(CLIENT_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $(CLIENT_OBJ) $(LIB) $(CLIENT_LIBS) $(PNG_LIBS) $(LDLIBS)

$(BUILD)/tests/%.o: tests/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -Icore -Itests -MMD -MP -c $< -o $@

$(BUILD)/tests/test_%: $(BUILD)/tests/test_%.o $(TESTLIB_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

test: all $(TEST_BIN) $(TEST_EXTRA)
	@BUILD=$(BUILD) sh tests/run.sh

asan:
	$(MAKE) SANITIZE=1 test

# The tests of the threaded code (the optimizer's pool and its parallel
# phases) under ThreadSanitizer; any report fails them.
TSAN_TESTS := test_optimize test_optimize_ties
tsan:
	$(MAKE) SANITIZE=thread tsan-run

tsan-run: $(TSAN_TESTS:%=$(BUILD)/tests/%)
	@TSAN_OPTIONS="halt_on_error=1 exitcode=66 $(TSAN_OPTIONS)" BUILD=$(BUILD) \
	  RUN_BINS="$(TSAN_TESTS:%=$(BUILD)/tests/%)" RUN_SCRIPTS= sh tests/run.sh

ifndef RUN_RECIPE_DEFINED
run: all
	@mkdir -p var
	$(BUILD)/bvhopt gen sphere --tris 20000 -o var/sample_sphere.obj
	$(BUILD)/bvhopt run var/sample_sphere.obj --time-limit 5 --render 320x240
endif


# Installs missing Debian packages when root; otherwise prints the command.
deps:
	@missing=""; for p in $(DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -z "$$missing" ]; then echo "deps: all Debian packages present"; exit 0; fi; \
	if [ "$$(id -u)" = 0 ]; then \
	  echo "deps: installing$$missing"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get install -y --no-install-recommends $$missing || \
	  { apt-get update && apt-get install -y --no-install-recommends $$missing; }; \
	else \
	  echo "deps: missing Debian packages:$$missing"; \
	  echo "deps: run: sudo apt-get install -y$$missing"; exit 1; \
	fi

NEED_DEBS = $(DEBS) $(if $(filter test asan,$(MAKECMDGOALS)),$(TEST_DEBS))
check-deps:
	@{ pkg-config --exists $(PCS) && dpkg -s $(NEED_DEBS) >/dev/null; } 2>/dev/null || \
	  $(MAKE) --no-print-directory deps DEBS="$(NEED_DEBS)"

clean:
	rm -rf build build-asan build-tsan tests/bench/out

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
