/* routes.c - the route table and the helpers shared by the handlers. */
#include "routes.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

const route_t srv_routes[] = {
    {"GET", "/healthz", "", BODY_NONE, h_healthz},
    {"GET", "/metrics", "", BODY_NONE, h_metrics},
    {"POST", "/v1/meshes", "format", BODY_MESH, h_mesh_upload},
    {"GET", "/v1/meshes", "limit,after", BODY_NONE, h_mesh_list},
    {"GET", "/v1/meshes/{id}", "", BODY_NONE, h_mesh_get},
    {"DELETE", "/v1/meshes/{id}", "", BODY_NONE, h_mesh_delete},
    {"POST", "/v1/jobs", "format", BODY_JSON, h_job_submit},
    {"GET", "/v1/jobs", "status,mesh_id,limit,after", BODY_NONE, h_job_list},
    {"GET", "/v1/jobs/{id}", "", BODY_NONE, h_job_get},
    {"DELETE", "/v1/jobs/{id}", "", BODY_NONE, h_job_cancel},
    {"GET", "/v1/jobs/{id}/history", "since,format,limit", BODY_NONE, h_job_history},
    {"GET", "/v1/jobs/{id}/bvh", "format", BODY_NONE, h_job_bvh},
    {"GET", "/v1/jobs/{id}/render", "", BODY_NONE, h_job_render},
    {"GET", "/v1/jobs/{id}/image.png", "", BODY_NONE, h_job_image},
    {"GET", "/v1/jobs/{id}/heatmap.png", "", BODY_NONE, h_job_heatmap},
};
const int srv_nroutes = (int)(sizeof srv_routes / sizeof srv_routes[0]);

db_conn *route_db(req_t *r)
{
    db_conn *c = db_get(r->s);
    if (!c)
        http_error_retry(r, 503, "database_unavailable", 1, "cannot open the database");
    return c;
}

void route_db_error(req_t *r)
{
    db_conn *c = db_get(r->s);
    int rc = c ? db_take_failure(c) : SQLITE_CANTOPEN;
    switch (rc & 0xff) {
    case SQLITE_FULL:
        http_error(r, 507, "insufficient_storage", NULL,
                   "the disk holding the data directory is full: nothing was stored");
        return;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
        http_error_retry(r, 503, "database_busy", 1, "the database is busy; retry");
        return;
    case SQLITE_READONLY:
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
        http_error(r, 500, "storage", NULL, "the database cannot be written: %s",
                   sqlite3_errstr(rc));
        return;
    default:
        http_error(r, 500, "database", NULL, "database error");
    }
}

void route_storage_error(req_t *r, int en, const char *what)
{
    if (en == ENOSPC || en == EDQUOT)
        http_error(r, 507, "insufficient_storage", NULL, "%s: %s", what, strerror(en));
    else
        http_error(r, 500, "storage", NULL, "%s: %s", what, strerror(en));
}

int route_u64(req_t *r, const char *key, uint64_t def, uint64_t *out)
{
    const char *v = http_query(r, key);
    if (!v) {
        *out = def;
        return 0;
    }
    char *end;
    errno = 0;
    unsigned long long x = strtoull(v, &end, 10);
    if (!*v || *end || errno || v[0] == '-' || v[0] == '+' || v[0] == ' ') {
        http_error(r, 400, "invalid_parameter", key, "'%s' must be a non-negative integer", key);
        return -1;
    }
    *out = x;
    return 0;
}

int route_after(req_t *r, db_conn *c, char kind, int64_t (*seq)(db_conn *, const char *),
                int64_t *out)
{
    *out = 0;
    const char *a = http_query(r, "after");
    if (!a)
        return 0;
    int64_t v = util_id_valid(kind, a) ? seq(c, a) : 0;
    if (v < 0) {
        route_db_error(r);
        return -1;
    }
    if (v == 0) {
        http_error(r, 400, "invalid_parameter", "after", "'after' is not a known %s id",
                   kind == 'j' ? "job" : "mesh");
        return -1;
    }
    *out = v;
    return 0;
}

void route_send_page(req_t *r, cJSON *o, cJSON *arr, int more)
{
    cJSON *last = cJSON_GetArrayItem(arr, cJSON_GetArraySize(arr) - 1);
    if (more && last)
        cJSON_AddStringToObject(o, "next",
                                cJSON_GetObjectItemCaseSensitive(last, "id")->valuestring);
    else
        cJSON_AddNullToObject(o, "next");
    http_send_json(r, 200, o);
}

int route_limit(req_t *r, int def, int max, int *out)
{
    uint64_t v;
    if (route_u64(r, "limit", (uint64_t)def, &v))
        return -1;
    if (v < 1 || v > (uint64_t)max) {
        http_error(r, 400, "invalid_parameter", "limit", "'limit' must be in [1, %d]", max);
        return -1;
    }
    *out = (int)v;
    return 0;
}
