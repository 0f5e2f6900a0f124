/* ui_assets.h - files compiled into the daemon: the dashboard (server/ui/,
 * served at / and /ui/NAME) and the JSON Schemas (schema/NAME.schema.json,
 * served at /v1/schema/NAME). server/server.mk generates their bytes with
 * server/ui_embed.sh; nothing is read from disk at run time. */
#ifndef BVHOPTD_UI_ASSETS_H
#define BVHOPTD_UI_ASSETS_H

#include <stddef.h>

typedef struct ui_asset {
    const char *name;          /* base name: "app.js", "job_request.schema.json" */
    const unsigned char *data; /* the file's bytes */
    size_t len;
} ui_asset;

/* The dashboard file / schema called name, or NULL. */
const ui_asset *ui_asset_find(const char *name);
const ui_asset *ui_schema_find(const char *name);

/* Media type for a file name (by extension). */
const char *ui_media_type(const char *name);

/* 1 if url is served without the bearer token: the dashboard's static files
 * (/, /ui/...), which hold no job data. */
int ui_public_path(const char *url);

#endif
