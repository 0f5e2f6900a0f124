# server/server.mk - the daemon bvhoptd (included by the top-level Makefile).
# Needs libmicrohttpd, cJSON, SQLite, libpq (the PostgreSQL back end) and nettle
# (SHA-256; libpng is already a project dep); the server tests use curl,
# python3-jsonschema, the sqlite3 CLI (PRAGMA integrity_check after kill -9), a
# throwaway PostgreSQL 15 cluster (Debian postgresql), nginx, and for the
# dashboard's browser test (tests/server/test_ui.sh) headless Chromium through
# chromium-driver and python3-selenium.

SERVER_PCS    := libmicrohttpd libcjson sqlite3 nettle libpq
SERVER_SRC    := $(wildcard server/*.c)
SERVER_OBJ    := $(SERVER_SRC:%.c=$(BUILD)/%.o)
SERVER_CFLAGS  = $(shell pkg-config --cflags $(SERVER_PCS) 2>/dev/null)
SERVER_LIBS    = $(shell pkg-config --libs $(SERVER_PCS) 2>/dev/null || echo -lmicrohttpd -lcjson -lsqlite3 -lnettle -lpq)

DEBS += libmicrohttpd-dev libcjson-dev libsqlite3-dev nettle-dev libpq-dev
TEST_DEBS += curl python3 python3-jsonschema python3-yaml sqlite3 postgresql nginx chromium \
        chromium-driver python3-selenium
PCS  += $(SERVER_PCS)

all: $(BUILD)/bvhoptd

$(BUILD)/server/%.o: server/%.c | $(PUBLIC_INC)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(SERVER_CFLAGS) $(PNG_CFLAGS) -I$(BUILD)/include -I$(BUILD)/server -MMD -MP \
	  -c $< -o $@

# The SQL migrations under schema/ are the single source of both schemas:
# each is compiled in as a C string.
SCHEMA_INC := $(BUILD)/server/schema_sql.inc $(BUILD)/server/sqlite_002.inc \
              $(BUILD)/server/sqlite_003.inc $(BUILD)/server/pg_001.inc \
              $(BUILD)/server/pg_002.inc $(BUILD)/server/pg_003.inc \
              $(BUILD)/server/sqlite_004.inc $(BUILD)/server/pg_004.inc
$(BUILD)/server/schema_sql.inc: schema/schema.sql
$(BUILD)/server/sqlite_002.inc: schema/migrations/002_leases.sql
$(BUILD)/server/pg_001.inc: schema/pg/001_schema.sql
$(BUILD)/server/pg_002.inc: schema/pg/002_leases.sql
$(BUILD)/server/sqlite_003.inc: schema/migrations/003_batches.sql
$(BUILD)/server/pg_003.inc: schema/pg/003_batches.sql
$(BUILD)/server/sqlite_004.inc: schema/migrations/004_heatmap_before.sql
$(BUILD)/server/pg_004.inc: schema/pg/004_heatmap_before.sql
$(SCHEMA_INC):
	@mkdir -p $(@D)
	sed -e 's/\\/\\\\/g' -e 's/"/\\"/g' -e 's/^/"/' -e 's/$$/\\n"/' $< > $@

$(BUILD)/server/schema_sql.o: $(SCHEMA_INC)

# The dashboard (server/ui/) and the JSON Schemas are compiled in as byte
# arrays (server/ui_embed.sh: sh, od and sed), served by routes_ui.c.
UI_FILES     := $(sort $(wildcard server/ui/*.html server/ui/*.js server/ui/*.css server/ui/*.svg))
SCHEMA_FILES := $(sort $(wildcard schema/*.schema.json))

$(BUILD)/server/ui_assets.inc: $(UI_FILES) server/ui_embed.sh
	@mkdir -p $(@D)
	sh server/ui_embed.sh $@ ui_files $(UI_FILES)

$(BUILD)/server/ui_schema.inc: $(SCHEMA_FILES) server/ui_embed.sh
	@mkdir -p $(@D)
	sh server/ui_embed.sh $@ ui_schemas $(SCHEMA_FILES)

$(BUILD)/server/routes_ui.o: $(BUILD)/server/ui_assets.inc $(BUILD)/server/ui_schema.inc

$(BUILD)/bvhoptd: $(SERVER_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $(SERVER_OBJ) $(LIB) $(SERVER_LIBS) $(PNG_LIBS) $(LDLIBS)

# Unit tests of the daemon's pure parts (every server object but main.o).
SERVER_LIB_OBJ := $(filter-out $(BUILD)/server/main.o,$(SERVER_OBJ))

$(BUILD)/tests/server/%.o: tests/server/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(SERVER_CFLAGS) -Icore -Iserver -Itests -MMD -MP -c $< -o $@

$(BUILD)/tests/test_server_units: $(BUILD)/tests/server/test_server_units.o $(SERVER_LIB_OBJ) \
		$(TESTLIB_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(SERVER_LIBS) $(PNG_LIBS) $(LDLIBS)

# The parameter table against the JSON Schema (needs cJSON only).
$(BUILD)/tests/test_params_schema: $(BUILD)/tests/server/test_params_schema.o $(TESTLIB_OBJ) $(LIB)
	$(CC) $(LDFLAGS) -o $@ $^ $(SERVER_LIBS) $(LDLIBS)

# The shell tests tests/server/test_*.sh need the daemon and the CLI built.
TEST_EXTRA += $(BUILD)/test_server_units_deps $(BUILD)/tests/test_server_units \
              $(BUILD)/tests/test_params_schema
.PHONY: $(BUILD)/test_server_units_deps
$(BUILD)/test_server_units_deps: $(BUILD)/bvhoptd $(BUILD)/bvhopt

# `make run`: the daemon in the foreground with the defaults (127.0.0.1:8080, ./var).
RUN_RECIPE_DEFINED := 1
run: all
	@mkdir -p var
	$(BUILD)/bvhoptd --listen 127.0.0.1:8080 --data ./var
