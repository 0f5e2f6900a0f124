# tests/bench/bench.mk - `make bench [QUICK=1]`: the evaluation report.
# Included by the top-level Makefile. Builds the harnesses into $(BUILD)/bench/
# and runs tests/bench/run.sh, which writes tests/bench/out/report.md and the
# SVG figures next to it and prints the main table.
#
# Embree 3, tinyobjloader, g++ and wrk are bench-only dependencies: `make bench`
# installs them like `make deps` does (apt-get when root, otherwise it prints
# the command); `make`, `make test` and the project itself never need them.

BENCH_DIR   := $(BUILD)/bench
BENCH_DEBS  := libembree-dev libtinyobjloader-dev g++ wrk
BENCH_UTIL  := $(BENCH_DIR)/bench_util.o
BENCH_MESH  := $(BENCH_DIR)/bench_mesh.o
BENCH_PROGS := $(addprefix $(BENCH_DIR)/,bench_load bench_build bench_opt bench_trace \
  bench_embree bench_tinyobj bench_report bench_par)
CXX         ?= g++
BENCH_CXXFLAGS := -std=c++11 $(OPT) -Wall -Wextra -D_DEFAULT_SOURCE -D_GNU_SOURCE
TINYOBJ_CFLAGS = $(shell pkg-config --cflags tinyobjloader 2>/dev/null)
TINYOBJ_LIBS   = $(shell pkg-config --libs tinyobjloader 2>/dev/null || echo -ltinyobjloader)
QUICK ?= 0

.PHONY: bench bench-bins
bench: DEBS += $(BENCH_DEBS) $(TEST_DEBS)
bench:
	@$(MAKE) --no-print-directory deps DEBS="$(DEBS)"
	@$(MAKE) --no-print-directory bench-bins
	@BUILD="$(BUILD)" QUICK="$(QUICK)" CC="$(CC)" CFLAGS_USED="$(CFLAGS)" \
	  CXX_USED="$(CXX) $(BENCH_CXXFLAGS)" sh tests/bench/run.sh

bench-bins: $(LIB) $(BUILD)/bvhopt $(BENCH_PROGS)

# The service section (tests/bench/bench_service.sh: wrk against the daemon).
ifneq ($(wildcard server/main.c),)
bench-bins: $(BUILD)/bvhoptd
endif

$(BENCH_DIR)/%.o: tests/bench/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -Icore -Itests/bench -MMD -MP -c $< -o $@

$(BENCH_DIR)/bench_load: $(BENCH_DIR)/bench_load.o $(BENCH_UTIL) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

$(BENCH_DIR)/bench_build: $(BENCH_DIR)/bench_build.o $(BENCH_MESH) $(BENCH_UTIL) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

$(BENCH_DIR)/bench_par: $(BENCH_DIR)/bench_par.o $(BENCH_MESH) $(BENCH_UTIL) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

# The optimizer and tracer harnesses share the bench's rays (bench_rays.c).
$(addprefix $(BENCH_DIR)/,bench_opt bench_trace): $(BENCH_DIR)/%: $(BENCH_DIR)/%.o \
  $(BENCH_DIR)/bench_rays.o $(BENCH_MESH) $(BENCH_UTIL) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

# The report writer and its SVG plotting need libc and libm only.
BENCH_REPORT_OBJ := $(addprefix $(BENCH_DIR)/,bench_report.o report_db.o report_opt.o \
  report_core.o report_gain.o report_scale.o report_par.o svg.o)
$(BENCH_DIR)/bench_report: $(BENCH_REPORT_OBJ)
	$(CC) $(LDFLAGS) -o $@ $^ $(LDLIBS)

$(BENCH_DIR)/bench_embree: $(BENCH_DIR)/bench_embree.o $(BENCH_MESH) $(BENCH_UTIL) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ -lembree3 $(LDLIBS)

$(BENCH_DIR)/bench_tinyobj: tests/bench/bench_tinyobj.cpp $(BENCH_UTIL) tests/bench/bench_util.h
	@mkdir -p $(@D)
	$(CXX) $(BENCH_CXXFLAGS) $(TINYOBJ_CFLAGS) -Itests/bench -o $@ $< $(BENCH_UTIL) \
	  $(LDFLAGS) $(TINYOBJ_LIBS) $(LDLIBS)
