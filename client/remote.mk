# client/remote.mk - the remote commands of bvhopt (submit, status, list, cancel,
# history, bvh, render, image, batch) talk to bvhoptd over libcurl and parse
# its answers with cJSON. Included by the top-level Makefile, which compiles
# client objects with $(CLIENT_CFLAGS) and links bvhopt with $(CLIENT_LIBS).

REMOTE_PCS    := libcurl libcjson
REMOTE_CFLAGS := $(shell pkg-config --cflags $(REMOTE_PCS) 2>/dev/null || echo -I/usr/include/cjson)
REMOTE_LIBS   := $(shell pkg-config --libs $(REMOTE_PCS) 2>/dev/null || echo -lcurl -lcjson)

DEBS += libcurl4-openssl-dev libcjson-dev
PCS  += $(REMOTE_PCS)

CLIENT_CFLAGS += $(REMOTE_CFLAGS)
CLIENT_LIBS   += $(REMOTE_LIBS)
