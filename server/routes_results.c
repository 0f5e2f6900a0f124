/* routes_results.c - a job's outputs: /history (streamed JSON or CSV),
 * /bvh (the stored binary BVH streamed as is, or turned into the JSON form
 * node by node while it streams: constant memory whatever the tree's size),
 * /render, /image.png, /heatmap.png, /heatmap_before.png. Blobs come from the store (store.h). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_util.h"
#include "routes.h"
#include "stream.h"
#include "util.h"

/* The job has no such output: 409 while it may still get one, else 404. */
static void no_output(req_t *r, const job_row *j, const char *what)
{
    if (!store_is_final(j->status))
        http_error(r, 409, "not_ready", NULL, "job %s is %s: no %s yet", j->id, j->status, what);
    else
        http_error(r, 404, "no_result", NULL, "job %s (%s) has no %s", j->id, j->status, what);
}

/* ---------- history ---------- */

#define HIST_PAGE 1000

typedef struct hist_state {
    srv_t *s;
    int64_t seq;
    uint64_t since, next, remaining; /* rows with iteration >= next come next */
    int csv, phase;
    char id[ID_BUF];
    char status[16];
    pstream *ps; /* while a page is read */
} hist_state;

static int hist_row(void *ctx, const opt_progress *p)
{
    hist_state *h = ctx;
    pstream *ps = h->ps;
    if (h->csv) {
        char line[128];
        int n = snprintf(line, sizeof line, "%llu,%.17g,%.17g,%llu\n",
                         (unsigned long long)p->iteration, p->cost, p->seconds,
                         (unsigned long long)p->moved);
        if (pstream_write(ps, line, (size_t)n))
            return -1;
    } else {
        json_out *j = &ps->j;
        json_obj_begin(j);
        json_key(j, "iteration"), json_uint(j, p->iteration);
        json_key(j, "cost"), json_num(j, p->cost);
        json_key(j, "seconds"), json_num(j, p->seconds);
        json_key(j, "moved"), json_uint(j, p->moved);
        json_obj_end(j);
    }
    h->next = p->iteration + 1;
    return 0;
}

static int hist_produce(pstream *ps)
{
    hist_state *h = ps->state;
    json_out *j = &ps->j;
    if (h->phase == 0) {
        if (h->csv) {
            if (pstream_write(ps, "iteration,cost,seconds,moved\n", 29))
                return -1;
        } else {
            json_obj_begin(j);
            json_key(j, "job_id"), json_str(j, h->id);
            json_key(j, "status"), json_str(j, h->status);
            json_key(j, "since"), json_uint(j, h->since);
            json_key(j, "history"), json_arr_begin(j);
        }
        h->phase = 1;
    }
    while (h->phase == 1 && ps->n < PSTREAM_CHUNK) {
        uint64_t page = h->remaining < HIST_PAGE ? h->remaining : HIST_PAGE;
        if (page == 0) {
            h->phase = 2;
            break;
        }
        h->ps = ps;
        uint64_t got = 0;
        if (h->s->st->history(h->s, h->seq, h->next, page, hist_row, h, &got))
            return -1;
        h->remaining -= got;
        if (got < page)
            h->phase = 2;
        if (!h->csv && json_finish(j))
            return -1;
    }
    if (h->phase < 2)
        return 0;
    if (!h->csv) {
        json_arr_end(j);
        json_key(j, "next_since"), json_uint(j, h->next);
        json_obj_end(j);
        if (json_finish(j) || pstream_write(ps, "\n", 1))
            return -1;
    }
    return 1;
}

void h_job_history(req_t *r)
{
    uint64_t since, limit;
    if (route_u64(r, "since", 0, &since) || route_u64(r, "limit", UINT64_MAX, &limit))
        return;
    if (limit == 0) {
        http_error(r, 400, "invalid_parameter", "limit", "'limit' must be at least 1");
        return;
    }
    if (since > (uint64_t)INT64_MAX) {
        http_error(r, 400, "invalid_parameter", "since", "'since' is too large");
        return;
    }
    const char *fmt = http_query(r, "format");
    if (fmt && strcmp(fmt, "json") && strcmp(fmt, "csv")) {
        http_error(r, 400, "invalid_parameter", "format", "'format' must be json or csv");
        return;
    }
    job_row j;
    if (!route_job(r, &j))
        return;
    hist_state *h = calloc(1, sizeof *h);
    if (!h) {
        job_row_free(&j);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    h->s = r->s;
    h->seq = j.seq;
    h->since = since;
    h->next = since;
    h->remaining = limit;
    h->csv = fmt && !strcmp(fmt, "csv");
    memcpy(h->id, j.id, ID_BUF);
    snprintf(h->status, sizeof h->status, "%s", j.status);
    job_row_free(&j);
    int csv = h->csv;
    http_send(r, 200,
              pstream_response(pstream_new(hist_produce, h, free),
                               csv ? "text/csv; charset=utf-8" : "application/json"));
}

/* ---------- bvh ---------- */

#define BIN_HEADER 64u
#define BIN_NODE 36u
#define NODES_PER_READ 512u

typedef struct bvh_state {
    store_blob *blob;
    uint32_t nnodes, ntris, root;
    double offset[3];
    int phase;
    uint32_t i;
    unsigned char buf[NODES_PER_READ * BIN_NODE];
} bvh_state;

static void bvh_state_free(void *p)
{
    bvh_state *b = p;
    if (b->blob)
        b->blob->close(b->blob);
    free(b);
}

/* Reads exactly len bytes of the blob; 0 or -1 (error or early end). */
static int blob_read_all(store_blob *blob, void *buf, size_t len)
{
    size_t got = 0;
    while (got < len) {
        ssize_t n = blob->read(blob, (char *)buf + got, len - got);
        if (n <= 0)
            return -1;
        got += (size_t)n;
    }
    return 0;
}

static uint32_t get_u32(const unsigned char *b)
{
    return (uint32_t)b[0] | (uint32_t)b[1] << 8 | (uint32_t)b[2] << 16 | (uint32_t)b[3] << 24;
}

static float get_f32(const unsigned char *b)
{
    uint32_t v = get_u32(b);
    float f;
    memcpy(&f, &v, sizeof f);
    return f;
}

/* The header of the stored binary BVH (core/bvh_io.h), checked against the
 * blob's size. 0 or -1. */
static int read_header(bvh_state *b)
{
    unsigned char h[BIN_HEADER];
    if (blob_read_all(b->blob, h, sizeof h) || memcmp(h, "BVHOPTB", 8) || get_u32(h + 8) != 1 ||
        get_u32(h + 12) != 0x01020304u)
        return -1;
    b->nnodes = get_u32(h + 16);
    b->ntris = get_u32(h + 20);
    b->root = get_u32(h + 24);
    for (int k = 0; k < 3; k++) {
        uint64_t v = (uint64_t)get_u32(h + 32 + 8 * k) | (uint64_t)get_u32(h + 36 + 8 * k) << 32;
        memcpy(&b->offset[k], &v, sizeof v);
    }
    uint64_t want = BIN_HEADER + (uint64_t)b->nnodes * BIN_NODE + (uint64_t)b->ntris * 4;
    return want == b->blob->size && b->nnodes > 0 && b->root < b->nnodes ? 0 : -1;
}

static void vec3f(json_out *j, const char *key, const unsigned char *p)
{
    json_key(j, key);
    json_arr_begin(j);
    for (int k = 0; k < 3; k++)
        json_float(j, get_f32(p + 4 * k));
    json_arr_end(j);
}

/* The JSON form of bvh_io.h, the same bytes bvh_write_json writes,
 * produced from the binary blob a few hundred nodes at a time. */
static int bvh_json_produce(pstream *ps)
{
    bvh_state *b = ps->state;
    json_out *j = &ps->j;
    if (b->phase == 0) {
        json_obj_begin(j);
        json_key(j, "format"), json_str(j, "bvhopt-bvh");
        json_key(j, "version"), json_int(j, 1);
        json_key(j, "offset");
        json_arr_begin(j);
        for (int k = 0; k < 3; k++)
            json_num(j, b->offset[k]);
        json_arr_end(j);
        json_key(j, "triangles"), json_uint(j, b->ntris);
        json_key(j, "root"), json_uint(j, b->root);
        json_key(j, "node_count"), json_uint(j, b->nnodes);
        json_key(j, "nodes"), json_arr_begin(j);
        b->phase = 1;
        b->i = 0;
    }
    while (b->phase == 1 && ps->n < PSTREAM_CHUNK) {
        uint32_t n = b->nnodes - b->i < NODES_PER_READ ? b->nnodes - b->i : NODES_PER_READ;
        if (blob_read_all(b->blob, b->buf, (size_t)n * BIN_NODE))
            return -1;
        for (uint32_t k = 0; k < n; k++) {
            const unsigned char *p = b->buf + (size_t)k * BIN_NODE;
            uint32_t count = get_u32(p + 32);
            json_obj_begin(j);
            vec3f(j, "lo", p);
            vec3f(j, "hi", p + 12);
            if (count) {
                json_key(j, "first"), json_uint(j, get_u32(p + 24));
                json_key(j, "count"), json_uint(j, count);
            } else {
                json_key(j, "children");
                json_arr_begin(j);
                json_uint(j, get_u32(p + 24));
                json_uint(j, get_u32(p + 28));
                json_arr_end(j);
            }
            json_obj_end(j);
        }
        b->i += n;
        if (json_finish(j))
            return -1;
        if (b->i == b->nnodes) {
            json_arr_end(j);
            json_key(j, "tris"), json_arr_begin(j);
            b->phase = 2;
            b->i = 0;
        }
    }
    while (b->phase == 2 && ps->n < PSTREAM_CHUNK) {
        uint32_t n = b->ntris - b->i < 4096 ? b->ntris - b->i : 4096;
        if (blob_read_all(b->blob, b->buf, (size_t)n * 4))
            return -1;
        for (uint32_t k = 0; k < n; k++)
            json_uint(j, get_u32(b->buf + 4 * k));
        b->i += n;
        if (json_finish(j))
            return -1;
        if (b->i == b->ntris) {
            json_arr_end(j);
            json_obj_end(j);
            if (json_finish(j) || pstream_write(ps, "\n", 1))
                return -1;
            return 1;
        }
    }
    return 0;
}

/* A blob streamed as is, PSTREAM_CHUNK bytes at a time. */
static int blob_produce(pstream *ps)
{
    bvh_state *b = ps->state;
    char buf[PSTREAM_CHUNK];
    ssize_t n = b->blob->read(b->blob, buf, sizeof buf);
    if (n < 0)
        return -1;
    if (n == 0)
        return 1;
    return pstream_write(ps, buf, (size_t)n) ? -1 : 0;
}

/* Opens result blob `kind` of the job (answering 404 / 409 / 5xx itself
 * when there is none). NULL when answered. */
static bvh_state *open_result(req_t *r, const job_row *j, int kind, const char *what)
{
    store_blob *blob = NULL;
    int rc = r->s->st->blob_open(r->s, j->id, kind, &blob);
    if (rc < 0) {
        route_db_error(r);
        return NULL;
    }
    if (rc == 0) {
        if (kind != RES_BVH && j->result)
            http_error(r, 404, "no_image", NULL,
                       "job %s kept no %s (see render.image / render.heatmap)", j->id, what);
        else
            no_output(r, j, what);
        return NULL;
    }
    bvh_state *b = calloc(1, sizeof *b);
    if (!b) {
        blob->close(blob);
        http_error(r, 500, "internal", NULL, "out of memory");
        return NULL;
    }
    b->blob = blob;
    return b;
}

void h_job_bvh(req_t *r)
{
    const char *fmt = http_query(r, "format");
    if (fmt && strcmp(fmt, "json") && strcmp(fmt, "binary")) {
        http_error(r, 400, "invalid_parameter", "format", "'format' must be json or binary");
        return;
    }
    int binary = fmt && !strcmp(fmt, "binary");
    job_row j;
    if (!route_job(r, &j))
        return;
    bvh_state *b = open_result(r, &j, RES_BVH, "BVH");
    job_row_free(&j);
    if (!b)
        return;
    if (binary) {
        http_send(r, 200,
                  pstream_response(pstream_new(blob_produce, b, bvh_state_free),
                                   "application/octet-stream"));
        return;
    }
    if (read_header(b)) {
        bvh_state_free(b);
        http_error(r, 500, "storage", NULL, "stored BVH unreadable: bad header or size");
        return;
    }
    http_send(r, 200,
              pstream_response(pstream_new(bvh_json_produce, b, bvh_state_free),
                               "application/json"));
}

/* ---------- render and images ---------- */

void h_job_render(req_t *r)
{
    job_row j;
    if (!route_job(r, &j))
        return;
    cJSON *res = j.result ? json_parse_trusted(j.result) : NULL;
    cJSON *render = res ? cJSON_DetachItemFromObjectCaseSensitive(res, "render") : NULL;
    cJSON_Delete(res);
    if (!render) {
        if (j.result)
            http_error(r, 404, "no_render", NULL,
                       "job %s was submitted without render parameters", j.id);
        else
            no_output(r, &j, "render statistics");
        job_row_free(&j);
        return;
    }
    cJSON *o = cJSON_CreateObject();
    cJSON_AddStringToObject(o, "job_id", j.id);
    cJSON_AddStringToObject(o, "status", j.status);
    cJSON_AddItemToObject(o, "render", render);
    job_row_free(&j);
    http_send_json(r, 200, o);
}

static ssize_t png_reader(void *cls, uint64_t pos, char *out, size_t max)
{
    (void)pos;
    bvh_state *b = cls;
    ssize_t n = b->blob->read(b->blob, out, max);
    return n < 0 ? MHD_CONTENT_READER_END_WITH_ERROR
                 : n == 0 ? MHD_CONTENT_READER_END_OF_STREAM : n;
}

static void send_png(req_t *r, int kind)
{
    job_row j;
    if (!route_job(r, &j))
        return;
    bvh_state *b = open_result(r, &j, kind, kind == RES_PNG ? "image" : "heat map");
    job_row_free(&j);
    if (!b)
        return;
    struct MHD_Response *resp =
        MHD_create_response_from_callback(b->blob->size, 32 * 1024, png_reader, b, bvh_state_free);
    if (!resp) {
        bvh_state_free(b);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    MHD_add_response_header(resp, "Content-Type", "image/png");
    http_send(r, 200, resp);
}

void h_job_image(req_t *r) { send_png(r, RES_PNG); }
void h_job_heatmap(req_t *r) { send_png(r, RES_HEAT); }
void h_job_heatmap_before(req_t *r) { send_png(r, RES_HEAT0); }
