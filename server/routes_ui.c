/* routes_ui.c - the dashboard's static files (GET /, GET /ui/NAME) and the
 * JSON Schemas (GET /v1/schema/NAME), all compiled in (ui_assets.h). The
 * page builds its job form from /v1/schema/job_request.schema.json, so the
 * form and the server's validation come from one file. */
#include "ui_assets.h"

#include <string.h>

#include "routes.h"

#include "ui_assets.inc"
#include "ui_schema.inc"

static const ui_asset *find_in(const ui_asset *t, size_t n, const char *name)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(t[i].name, name))
            return &t[i];
    return NULL;
}

const ui_asset *ui_asset_find(const char *name)
{
    return find_in(ui_files, sizeof ui_files / sizeof ui_files[0], name);
}

const ui_asset *ui_schema_find(const char *name)
{
    return find_in(ui_schemas, sizeof ui_schemas / sizeof ui_schemas[0], name);
}

const char *ui_media_type(const char *name)
{
    static const struct {
        const char *ext, *type;
    } T[] = {{".html", "text/html; charset=utf-8"},
             {".js", "text/javascript; charset=utf-8"},
             {".css", "text/css; charset=utf-8"},
             {".svg", "image/svg+xml"},
             {".json", "application/schema+json"}};
    size_t n = strlen(name);
    for (size_t i = 0; i < sizeof T / sizeof T[0]; i++) {
        size_t m = strlen(T[i].ext);
        if (n > m && !strcmp(name + n - m, T[i].ext))
            return T[i].type;
    }
    return "application/octet-stream";
}

int ui_public_path(const char *url)
{
    return !strcmp(url, "/") || !strncmp(url, "/ui/", 4);
}

/* The {id} segment here is a file name, only ever compared (strcmp) with the
 * names compiled in: no path is built from it. */
static void send_asset(req_t *r, const ui_asset *a, const char *what)
{
    if (!a) {
        http_error(r, 404, "not_found", NULL, "no %s with name '%.64s'", what, r->id);
        return;
    }
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(a->len, (void *)a->data, MHD_RESPMEM_PERSISTENT);
    if (resp) {
        MHD_add_response_header(resp, "Content-Type", ui_media_type(a->name));
        MHD_add_response_header(resp, "Cache-Control", "no-cache");
    }
    http_send(r, 200, resp);
}

void h_ui_index(req_t *r) { send_asset(r, ui_asset_find("index.html"), "dashboard file"); }

void h_ui_asset(req_t *r)
{
    const ui_asset *a = ui_asset_find(r->id);
    if (a && !strcmp(a->name, "index.html"))
        a = NULL; /* served at / only: one URL per page */
    send_asset(r, a, "dashboard file");
}

void h_schema(req_t *r) { send_asset(r, ui_schema_find(r->id), "schema"); }
