/* routes_batches.c - POST/GET /v1/batches, GET/DELETE /v1/batches/{id} and
 * GET /v1/batches/{id}/table (JSON or ?format=csv). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "batch_params.h"
#include "batchstore.h"
#include "job_params.h"
#include "json_util.h"
#include "meshstore.h"
#include "routes.h"
#include "running.h"
#include "util.h"
#include "worker.h"

/* How long DELETE waits for the batch's running jobs to stop. */
#define CANCEL_WAIT_S 2.0

int route_idem_key(req_t *r, const char **key)
{
    const char *k = http_header(r, "Idempotency-Key");
    *key = NULL;
    if (!k)
        return 0;
    size_t n = strlen(k);
    int ok = n >= 1 && n <= 255;
    for (size_t i = 0; ok && i < n; i++)
        ok = k[i] > 0x20 && k[i] < 0x7f;
    if (!ok) {
        http_error(r, 400, "invalid_header", "Idempotency-Key",
                   "'Idempotency-Key' must be 1 to 255 visible ASCII characters");
        return -1;
    }
    *key = k;
    return 0;
}

/* ---- the batch object ---- */

static int add_id(void *ctx, const job_row *j, const char *name)
{
    (void)name;
    cJSON *s = cJSON_CreateString(j->id);
    if (!s)
        return -1;
    cJSON_AddItemToArray(ctx, s);
    return 0;
}

/* The batch object with its job ids; NULL after answering the error. */
static cJSON *batch_full(req_t *r, const batch_row *b)
{
    cJSON *ids = cJSON_CreateArray();
    if (!ids || r->s->st->batch_members(r->s, b->seq, add_id, ids)) {
        cJSON_Delete(ids);
        route_db_error(r);
        return NULL;
    }
    cJSON *o = batch_json(b, ids, util_now_ms());
    if (!o)
        http_error(r, 500, "internal", NULL, "out of memory");
    return o;
}

/* The batch object as an answer (with Location when created, and the
 * replay header); NULL after answering the error. *final: every member is
 * final. */
static struct MHD_Response *batch_response(req_t *r, const char *id, int created, int replayed,
                                           int *final)
{
    batch_row b;
    int rc = r->s->st->batch_get(r->s, id, &b);
    if (rc != 1) {
        route_db_error(r);
        return NULL;
    }
    cJSON *o = batch_full(r, &b);
    *final = batch_final(&b);
    batch_row_free(&b);
    if (!o)
        return NULL;
    struct MHD_Response *resp = http_json_response(o);
    if (!resp) {
        http_error(r, 500, "internal", NULL, "out of memory");
        return NULL;
    }
    if (created) {
        char loc[64];
        snprintf(loc, sizeof loc, "/v1/batches/%s", id);
        MHD_add_response_header(resp, "Location", loc);
    }
    if (replayed)
        MHD_add_response_header(resp, "Idempotent-Replayed", "true");
    return resp;
}

/* POST: 202 (also for a replayed Idempotency-Key). */
static void send_batch_created(req_t *r, const char *id, int replayed)
{
    int final;
    struct MHD_Response *resp = batch_response(r, id, 1, replayed, &final);
    if (resp)
        http_send(r, 202, resp);
}

/* DELETE: 200 once every member is final, 202 while some still stop. */
static void send_batch_state(req_t *r, const char *id)
{
    int final;
    struct MHD_Response *resp = batch_response(r, id, 0, 0, &final);
    if (resp && final)
        http_send(r, 200, resp);
    else if (resp)
        http_send(r, 202, resp);
}

/* Multipart: stores mesh part k (as POST /v1/meshes does) and adds its id to
 * ids; an override keyed by the part's file name is re-keyed by its id. 0,
 * or -1 after answering. */
static int store_part(req_t *r, upload_t *u, int k, cJSON *ids, cJSON *ov)
{
    mesh_info mi;
    store_err se;
    int existed;
    char f[32];
    snprintf(f, sizeof f, "mesh[%d]", k);
    if (meshstore_stage(r->s, u, http_query(r, "format"), &mi, &se) ||
        r->s->st->mesh_put(r->s, u, &mi, &existed, &se)) {
        char msg[sizeof se.msg];
        snprintf(msg, sizeof msg, "part %d '%.80s': %.280s", k, u->filename, se.msg);
        memcpy(se.msg, msg, sizeof msg);
        if (se.status < 500)
            snprintf(se.field, sizeof se.field, "%s", f);
        route_store_err(r, &se);
        return -1;
    }
    if (!existed)
        util_log("mesh %s stored: %s, %u triangles (batch part %d)", mi.id, mi.format,
                 mi.triangles, k);
    cJSON_AddItemToArray(ids, cJSON_CreateString(mi.id));
    cJSON *o = ov && u->filename[0] ? cJSON_DetachItemFromObjectCaseSensitive(ov, u->filename)
                                    : NULL;
    if (o)
        cJSON_AddItemToObject(ov, mi.id, o);
    return 0;
}

/* Multipart: the meshes stored, the `batch` part with mesh_ids added, as
 * JSON text (malloc'd); NULL after answering. */
static char *multipart_body(req_t *r)
{
    if (!r->have_mesh) {
        http_error(r, 422, "missing_part", "mesh",
                   "a multipart batch needs 'mesh' parts (and optionally a 'batch' part)");
        return NULL;
    }
    size_t pos;
    int line, col;
    cJSON *root = r->have_params ? json_parse(membuf_text(&r->json), r->json.len, &pos, &line,
                                              &col)
                                 : cJSON_CreateObject();
    if (!root || !cJSON_IsObject(root)) {
        cJSON_Delete(root);
        http_error(r, root ? 422 : 400, root ? "invalid_type" : "invalid_json", "batch",
                   "the 'batch' part must be a JSON object: {\"params\", \"overrides\", "
                   "\"skip_done\"}");
        return NULL;
    }
    if (cJSON_GetObjectItemCaseSensitive(root, "mesh_ids")) {
        cJSON_Delete(root);
        http_error(r, 422, "unknown_field", "mesh_ids",
                   "'mesh_ids' is not allowed in a multipart batch: the mesh parts are the meshes");
        return NULL;
    }
    cJSON *ids = cJSON_AddArrayToObject(root, "mesh_ids");
    cJSON *ov = cJSON_GetObjectItemCaseSensitive(root, "overrides");
    if (!cJSON_IsObject(ov))
        ov = NULL;
    int rc = ids ? store_part(r, &r->up, 0, ids, ov) : -1;
    for (int k = 0; rc == 0 && k < r->nmore; k++)
        rc = store_part(r, &r->more_ups[k], k + 1, ids, ov);
    char *text = rc ? NULL : cJSON_PrintUnformatted(root);
    cJSON_Delete(root);
    if (!rc && !text)
        http_error(r, 500, "internal", NULL, "out of memory");
    return text;
}

void h_batch_submit(req_t *r)
{
    srv_t *s = r->s;
    const char *key;
    if (route_idem_key(r, &key))
        return;
    char *mp = NULL;
    if (r->in == IN_MULTIPART && (route_store(r) || !(mp = multipart_body(r))))
        return;
    bp_result bp;
    jp_error je;
    int bad = mp ? bp_parse(mp, strlen(mp), &s->lim, &bp, &je)
                 : bp_parse(membuf_text(&r->json), r->json.len, &s->lim, &bp, &je);
    free(mp);
    if (bad) {
        send_jp_error(r, &je);
        return;
    }
    if (route_store(r)) {
        bp_free(&bp);
        return;
    }
    cJSON *lim = jp_limits_json(&s->lim);
    char *limits = lim ? cJSON_PrintUnformatted(lim) : NULL;
    cJSON_Delete(lim);
    batch_item *items = calloc(bp.n, sizeof *items);
    store_err se;
    memset(&se, 0, sizeof se);
    char id[ID_BUF];
    int replayed = 0, rc = -1;
    if (limits && items) {
        for (size_t i = 0; i < bp.n; i++)
            items[i] = (batch_item){bp.mesh_ids[i], bp.params[i], bp.clamped[i]};
        batch_new n = {bp.request, limits, items, bp.n, bp.skip_done, s->lim.max_queue,
                       s->cfg.max_attempts, key, bp.fingerprint};
        rc = s->st->batch_submit(s, &n, id, &replayed, &se);
    } else {
        store_seterr(&se, 500, "internal", NULL, "out of memory");
    }
    size_t n = bp.n;
    free(items);
    free(limits);
    bp_free(&bp);
    if (rc) {
        route_store_err(r, &se);
        return;
    }
    if (replayed) {
        util_log("batch %s: Idempotency-Key replayed", id);
    } else {
        util_log("batch %s queued (%zu meshes)", id, n);
        worker_notify(s);
    }
    send_batch_created(r, id, replayed);
}

typedef struct list_ctx {
    cJSON *arr;
    int64_t now;
} list_ctx;

static void add_batch(void *ctx, const batch_row *b)
{
    list_ctx *lc = ctx;
    cJSON_AddItemToArray(lc->arr, batch_json(b, NULL, lc->now));
}

void h_batch_list(req_t *r)
{
    int limit;
    if (route_limit(r, 50, 500, &limit) || route_store(r))
        return;
    int64_t after;
    if (route_after(r, 'b', r->s->st->batch_seq, &after))
        return;
    cJSON *o = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(o, "batches");
    int more;
    list_ctx lc = {arr, util_now_ms()};
    if (!arr || r->s->st->batch_list(r->s, after, limit, add_batch, &lc, &more)) {
        cJSON_Delete(o);
        route_db_error(r);
        return;
    }
    route_send_page(r, o, arr, more);
}

void h_batch_get(req_t *r)
{
    batch_row b;
    if (!route_batch(r, &b))
        return;
    cJSON *o = batch_full(r, &b);
    batch_row_free(&b);
    if (o)
        http_send_json(r, 200, o);
}

/* ---- DELETE ---- */

typedef struct stop_ctx {
    srv_t *s;
    char (*ids)[ID_BUF];
    size_t n, cap;
} stop_ctx;

/* Collects the members running in this daemon (stopped at once). */
static int stop_local(void *ctx, const job_row *j, const char *name)
{
    (void)name;
    stop_ctx *sc = ctx;
    if (strcmp(j->status, "running") || !running_cancel(sc->s->running, j->id, CANCEL_USER))
        return 0;
    if (sc->n == sc->cap) {
        size_t cap = sc->cap ? sc->cap * 2 : 8;
        void *p = realloc(sc->ids, cap * sizeof *sc->ids);
        if (!p)
            return 0; /* it stops anyway; only the wait below skips it */
        sc->ids = p;
        sc->cap = cap;
    }
    memcpy(sc->ids[sc->n++], j->id, ID_BUF);
    return 0;
}

void h_batch_cancel(req_t *r)
{
    batch_row b;
    if (!route_batch(r, &b))
        return;
    char id[ID_BUF];
    memcpy(id, b.id, ID_BUF);
    int64_t seq = b.seq;
    int over = batch_final(&b);
    char was[16];
    snprintf(was, sizeof was, "%s", batch_status(&b));
    batch_row_free(&b);
    if (over) {
        http_error(r, 409, "batch_finished", NULL, "batch %s already finished (%s)", id, was);
        return;
    }
    int64_t cancelled = 0, flagged = 0;
    if (r->s->st->batch_cancel(r->s, seq, &cancelled, &flagged)) {
        route_db_error(r);
        return;
    }
    util_log("batch %s cancelled: %lld queued jobs cancelled, %lld running asked to stop", id,
             (long long)cancelled, (long long)flagged);
    if (flagged) {
        /* here: stopped at once; in another daemon: its lease renewal sees the flag */
        stop_ctx sc = {r->s, NULL, 0, 0};
        r->s->st->batch_members(r->s, seq, stop_local, &sc);
        double end = util_mono() + CANCEL_WAIT_S;
        for (size_t i = 0; i < sc.n; i++) {
            double left = end - util_mono();
            if (left > 0)
                worker_wait_final(r->s, sc.ids[i], left);
        }
        free(sc.ids);
    }
    send_batch_state(r, id);
}

/* ---- the table ---- */

typedef struct table_ctx {
    cJSON *rows;
    char *csv;
    size_t len, cap;
    int failed;
} table_ctx;

static int add_row(void *ctx, const job_row *j, const char *name)
{
    table_ctx *t = ctx;
    cJSON *row = batch_table_row(j, name);
    if (!row)
        return t->failed = -1;
    if (t->rows) {
        cJSON_AddItemToArray(t->rows, row);
        return 0;
    }
    int rc = batch_table_csv_row(row, &t->csv, &t->len, &t->cap);
    cJSON_Delete(row);
    return rc ? (t->failed = -1) : 0;
}

void h_batch_table(req_t *r)
{
    const char *fmt = http_query(r, "format");
    if (fmt && strcmp(fmt, "json") && strcmp(fmt, "csv")) {
        http_error(r, 400, "invalid_parameter", "format", "'format' must be json or csv");
        return;
    }
    int csv = fmt && !strcmp(fmt, "csv");
    batch_row b;
    if (!route_batch(r, &b))
        return;
    table_ctx t = {0};
    cJSON *o = NULL;
    if (csv) {
        for (int k = 0; batch_table_columns[k] && !t.failed; k++) {
            const char *c = batch_table_columns[k];
            size_t n = strlen(c);
            char *p = realloc(t.csv, t.len + n + 2);
            if (!p) {
                t.failed = -1;
                break;
            }
            t.csv = p;
            t.cap = t.len + n + 2;
            memcpy(t.csv + t.len, c, n);
            t.len += n;
            t.csv[t.len++] = batch_table_columns[k + 1] ? ',' : '\n';
            t.csv[t.len] = 0;
        }
    } else {
        o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "batch_id", b.id);
        cJSON_AddStringToObject(o, "status", batch_status(&b));
        cJSON *cols = cJSON_AddArrayToObject(o, "columns");
        for (int k = 0; cols && batch_table_columns[k]; k++)
            cJSON_AddItemToArray(cols, cJSON_CreateString(batch_table_columns[k]));
        t.rows = cJSON_AddArrayToObject(o, "rows");
        if (!t.rows)
            t.failed = -1;
    }
    int64_t seq = b.seq;
    batch_row_free(&b);
    int rc = t.failed ? 0 : r->s->st->batch_members(r->s, seq, add_row, &t);
    if (t.failed || rc) {
        cJSON_Delete(o);
        free(t.csv);
        if (t.failed)
            http_error(r, 500, "internal", NULL, "out of memory");
        else
            route_db_error(r);
        return;
    }
    if (!csv) {
        http_send_json(r, 200, o);
        return;
    }
    struct MHD_Response *resp =
        MHD_create_response_from_buffer(t.len, t.csv, MHD_RESPMEM_MUST_FREE);
    if (!resp)
        free(t.csv);
    else
        MHD_add_response_header(resp, "Content-Type", "text/csv; charset=utf-8");
    http_send(r, 200, resp);
}
