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
    {"GET", "/v1/jobs/{id}/heatmap_before.png", "", BODY_NONE, h_job_heatmap_before},
    {"GET", "/v1/jobs/{id}/events", "", BODY_NONE, h_job_events},
    {"POST", "/v1/batches", "format", BODY_BATCH, h_batch_submit},
    {"GET", "/v1/batches", "limit,after", BODY_NONE, h_batch_list},
    {"GET", "/v1/batches/{id}", "", BODY_NONE, h_batch_get},
    {"DELETE", "/v1/batches/{id}", "", BODY_NONE, h_batch_cancel},
    {"GET", "/v1/batches/{id}/table", "format", BODY_NONE, h_batch_table},
    {"GET", "/v1/schema/{id}", "", BODY_NONE, h_schema},
    {"GET", "/", "", BODY_NONE, h_ui_index},
    {"GET", "/ui/{id}", "", BODY_NONE, h_ui_asset},
};
const int srv_nroutes = (int)(sizeof srv_routes / sizeof srv_routes[0]);

int route_store(req_t *r)
{
    if (r->s->st->ping(r->s) == 0)
        return 0;
    http_error_retry(r, 503, "database_unavailable", 1,
                     "the database cannot be reached; retry");
    return -1;
}

/* Answers a lookup of {id} that found nothing (rc 0) or failed (rc < 0). */
static int lookup_answer(req_t *r, int rc, const char *what)
{
    if (rc < 0)
        route_db_error(r);
    else if (rc == 0)
        http_error(r, 404, "not_found", NULL, "no %s with id '%.64s'", what, r->id);
    return rc == 1;
}

int route_job(req_t *r, job_row *j)
{
    if (route_store(r))
        return 0;
    return lookup_answer(r, util_id_valid('j', r->id) ? r->s->st->job_get(r->s, r->id, j) : 0, "job");
}

int route_batch(req_t *r, batch_row *b)
{
    if (route_store(r))
        return 0;
    return lookup_answer(r, util_id_valid('b', r->id) ? r->s->st->batch_get(r->s, r->id, b) : 0,
                         "batch");
}

void route_db_error(req_t *r)
{
    char why[160];
    switch (r->s->st->take_failure(r->s, why, sizeof why)) {
    case SF_FULL:
        http_error(r, 507, "insufficient_storage", NULL,
                   "the disk holding the data directory is full: nothing was stored");
        return;
    case SF_BUSY:
        http_error_retry(r, 503, "database_busy", 1, "the database is busy; retry");
        return;
    case SF_UNAVAILABLE:
        http_error_retry(r, 503, "database_unavailable", 1,
                         "the database cannot be reached; retry");
        return;
    case SF_IO:
        http_error(r, 500, "storage", NULL, "the database cannot be written: %s", why);
        return;
    default:
        http_error(r, 500, "database", NULL, "database error");
    }
}

void send_jp_error(req_t *r, const jp_error *e)
{
    cJSON *extra = NULL;
    if (e->position >= 0) {
        extra = cJSON_CreateObject();
        cJSON_AddNumberToObject(extra, "position", (double)e->position);
        cJSON_AddNumberToObject(extra, "line", e->line);
        cJSON_AddNumberToObject(extra, "column", e->col);
    }
    http_error_extra(r, e->status, e->code, e->field[0] ? e->field : NULL, extra, e->msg);
}

void route_store_err(req_t *r, const store_err *e)
{
    if (e->status == 429 || e->status == 503)
        http_error_retry(r, e->status, e->code, e->status == 429 ? 5 : 1, e->msg);
    else
        http_error(r, e->status, e->code, e->field[0] ? e->field : NULL, "%s", e->msg);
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

int route_after(req_t *r, char kind, int64_t (*seq)(srv_t *, const char *), int64_t *out)
{
    *out = 0;
    const char *a = http_query(r, "after");
    if (!a)
        return 0;
    int64_t v = util_id_valid(kind, a) ? seq(r->s, a) : 0;
    if (v < 0) {
        route_db_error(r);
        return -1;
    }
    if (v == 0) {
        http_error(r, 400, "invalid_parameter", "after", "'after' is not a known %s id",
                   kind == 'j' ? "job" : kind == 'b' ? "batch" : "mesh");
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
