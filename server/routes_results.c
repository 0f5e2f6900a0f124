/* routes_results.c - a job's outputs: /history (streamed JSON or CSV),
 * /bvh (streamed JSON generated node by node, or the binary file), /render,
 * /image.png, /heatmap.png. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "bvh_io.h"
#include "json_util.h"
#include "jobstore.h"
#include "results.h"
#include "routes.h"
#include "stream.h"
#include "util.h"

static int find_job(req_t *r, db_conn *c, job_row *j)
{
    int rc = util_id_valid('j', r->id) ? jobstore_get(c, r->id, j) : 0;
    if (rc < 0)
        route_db_error(r);
    else if (rc == 0)
        http_error(r, 404, "not_found", NULL, "no job with id '%.64s'", r->id);
    return rc == 1;
}

/* The job has no such output: 409 while it may still get one, else 404. */
static void no_output(req_t *r, const job_row *j, const char *what)
{
    if (!jobstore_is_final(j->status))
        http_error(r, 409, "not_ready", NULL, "job %s is %s: no %s yet", j->id, j->status, what);
    else
        http_error(r, 404, "no_result", NULL, "job %s (%s) has no %s", j->id, j->status, what);
}

/* ---------- history ---------- */

#define HIST_PAGE 1000

static const char SQL_HIST_PAGE[] =
    "SELECT iteration, cost, seconds, moved FROM history WHERE job_seq = ?1 AND iteration >= ?2 "
    "ORDER BY iteration LIMIT ?3";

typedef struct hist_state {
    srv_t *s;
    int64_t seq;
    uint64_t since, next, remaining; /* rows with iteration >= next come next */
    int csv, phase;
    char id[ID_BUF];
    char status[16];
} hist_state;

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
    db_conn *c = db_get(h->s);
    if (!c)
        return -1;
    while (h->phase == 1 && ps->n < PSTREAM_CHUNK) {
        uint64_t page = h->remaining < HIST_PAGE ? h->remaining : HIST_PAGE;
        if (page == 0) {
            h->phase = 2;
            break;
        }
        sqlite3_stmt *st = db_prep(c, SQL_HIST_PAGE);
        if (!st)
            return -1;
        sqlite3_bind_int64(st, 1, h->seq);
        sqlite3_bind_int64(st, 2, (sqlite3_int64)h->next);
        sqlite3_bind_int64(st, 3, (sqlite3_int64)page);
        uint64_t got = 0;
        int rc;
        while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
            uint64_t it = (uint64_t)sqlite3_column_int64(st, 0);
            double cost = sqlite3_column_double(st, 1), sec = sqlite3_column_double(st, 2);
            uint64_t moved = (uint64_t)sqlite3_column_int64(st, 3);
            if (h->csv) {
                char line[128];
                int n = snprintf(line, sizeof line, "%llu,%.17g,%.17g,%llu\n",
                                 (unsigned long long)it, cost, sec, (unsigned long long)moved);
                if (pstream_write(ps, line, (size_t)n)) {
                    sqlite3_reset(st);
                    return -1;
                }
            } else {
                json_obj_begin(j);
                json_key(j, "iteration"), json_uint(j, it);
                json_key(j, "cost"), json_num(j, cost);
                json_key(j, "seconds"), json_num(j, sec);
                json_key(j, "moved"), json_uint(j, moved);
                json_obj_end(j);
            }
            h->next = it + 1;
            got++;
        }
        sqlite3_reset(st);
        if (rc != SQLITE_DONE)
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
    db_conn *c = route_db(r);
    job_row j;
    if (!c || !find_job(r, c, &j))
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

typedef struct bvh_state {
    bvh_t t;
    double offset[3];
    int phase;
    uint32_t i;
    int fd; /* binary: the open file */
} bvh_state;

static void bvh_state_free(void *p)
{
    bvh_state *b = p;
    if (b->fd >= 0)
        close(b->fd);
    bvh_free(&b->t);
    free(b);
}

static void vec3f(json_out *j, const char *key, const float v[3])
{
    json_key(j, key);
    json_arr_begin(j);
    for (int k = 0; k < 3; k++)
        json_float(j, v[k]);
    json_arr_end(j);
}

/* The JSON form of bvh_io.h, the same bytes bvh_write_json writes, produced
 * a chunk at a time. */
static int bvh_json_produce(pstream *ps)
{
    bvh_state *b = ps->state;
    json_out *j = &ps->j;
    const bvh_t *t = &b->t;
    if (b->phase == 0) {
        json_obj_begin(j);
        json_key(j, "format"), json_str(j, "bvhopt-bvh");
        json_key(j, "version"), json_int(j, 1);
        json_key(j, "offset");
        json_arr_begin(j);
        for (int k = 0; k < 3; k++)
            json_num(j, b->offset[k]);
        json_arr_end(j);
        json_key(j, "triangles"), json_uint(j, t->ntris);
        json_key(j, "root"), json_uint(j, t->root);
        json_key(j, "node_count"), json_uint(j, t->nnodes);
        json_key(j, "nodes"), json_arr_begin(j);
        b->phase = 1;
        b->i = 0;
    }
    while (b->phase == 1 && ps->n < PSTREAM_CHUNK) {
        uint32_t end = b->i + 512 < t->nnodes ? b->i + 512 : t->nnodes;
        for (; b->i < end; b->i++) {
            const bvh_node *n = &t->nodes[b->i];
            json_obj_begin(j);
            vec3f(j, "lo", n->lo);
            vec3f(j, "hi", n->hi);
            if (bvh_is_leaf(n)) {
                json_key(j, "first"), json_uint(j, n->left);
                json_key(j, "count"), json_uint(j, n->count);
            } else {
                json_key(j, "children");
                json_arr_begin(j);
                json_uint(j, n->left);
                json_uint(j, n->right);
                json_arr_end(j);
            }
            json_obj_end(j);
        }
        if (json_finish(j))
            return -1;
        if (b->i == t->nnodes) {
            json_arr_end(j);
            json_key(j, "tris"), json_arr_begin(j);
            b->phase = 2;
            b->i = 0;
        }
    }
    while (b->phase == 2 && ps->n < PSTREAM_CHUNK) {
        uint32_t end = b->i + 4096 < t->ntris ? b->i + 4096 : t->ntris;
        for (; b->i < end; b->i++)
            json_uint(j, t->tris[b->i]);
        if (json_finish(j))
            return -1;
        if (b->i == t->ntris) {
            json_arr_end(j);
            json_obj_end(j);
            if (json_finish(j) || pstream_write(ps, "\n", 1))
                return -1;
            return 1;
        }
    }
    return 0;
}

static int bvh_bin_produce(pstream *ps)
{
    bvh_state *b = ps->state;
    char buf[PSTREAM_CHUNK];
    ssize_t n;
    do
        n = read(b->fd, buf, sizeof buf);
    while (n < 0 && errno == EINTR);
    if (n < 0)
        return -1;
    if (n == 0)
        return 1;
    return pstream_write(ps, buf, (size_t)n) ? -1 : 0;
}

static int read_whole(int fd, char **out, size_t *len)
{
    struct stat sb;
    if (fstat(fd, &sb) || sb.st_size < 0)
        return -1;
    size_t n = (size_t)sb.st_size, got = 0;
    char *p = malloc(n ? n : 1);
    if (!p)
        return -1;
    while (got < n) {
        ssize_t k = read(fd, p + got, n - got);
        if (k < 0 && errno == EINTR)
            continue;
        if (k <= 0) {
            free(p);
            return -1;
        }
        got += (size_t)k;
    }
    *out = p;
    *len = n;
    return 0;
}

void h_job_bvh(req_t *r)
{
    const char *fmt = http_query(r, "format");
    if (fmt && strcmp(fmt, "json") && strcmp(fmt, "binary")) {
        http_error(r, 400, "invalid_parameter", "format", "'format' must be json or binary");
        return;
    }
    int binary = fmt && !strcmp(fmt, "binary");
    db_conn *c = route_db(r);
    job_row j;
    if (!c || !find_job(r, c, &j))
        return;
    char path[SRV_PATH_MAX];
    int fd = -1;
    if (j.bvh_file && !results_path(r->s, j.id, RES_BVH, path, sizeof path))
        fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        no_output(r, &j, "BVH");
        job_row_free(&j);
        return;
    }
    job_row_free(&j);
    bvh_state *b = calloc(1, sizeof *b);
    if (!b) {
        close(fd);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    b->fd = fd;
    if (binary) {
        http_send(r, 200,
                  pstream_response(pstream_new(bvh_bin_produce, b, bvh_state_free),
                                   "application/octet-stream"));
        return;
    }
    char *data;
    size_t len;
    char err[256];
    int rc = read_whole(fd, &data, &len);
    close(fd);
    b->fd = -1;
    if (rc == 0) {
        rc = bvh_read(data, len, &b->t, b->offset, err, sizeof err);
        free(data);
    } else {
        snprintf(err, sizeof err, "cannot read the stored BVH");
    }
    if (rc) {
        bvh_state_free(b);
        http_error(r, 500, "storage", NULL, "stored BVH unreadable: %s", err);
        return;
    }
    http_send(r, 200,
              pstream_response(pstream_new(bvh_json_produce, b, bvh_state_free),
                               "application/json"));
}

/* ---------- render and images ---------- */

void h_job_render(req_t *r)
{
    db_conn *c = route_db(r);
    job_row j;
    if (!c || !find_job(r, c, &j))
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

static void send_png(req_t *r, int kind)
{
    db_conn *c = route_db(r);
    job_row j;
    if (!c || !find_job(r, c, &j))
        return;
    int have = kind == RES_PNG ? j.image_file : j.heatmap_file;
    char path[SRV_PATH_MAX];
    int fd = -1;
    if (have && !results_path(r->s, j.id, kind, path, sizeof path))
        fd = open(path, O_RDONLY | O_CLOEXEC);
    struct stat sb;
    if (fd < 0 || fstat(fd, &sb)) {
        if (fd >= 0)
            close(fd);
        if (j.result && !have)
            http_error(r, 404, "no_image", NULL, "job %s kept no %s (see render.image / "
                       "render.heatmap)", j.id, kind == RES_PNG ? "image" : "heat map");
        else
            no_output(r, &j, kind == RES_PNG ? "image" : "heat map");
        job_row_free(&j);
        return;
    }
    job_row_free(&j);
    struct MHD_Response *resp = MHD_create_response_from_fd((uint64_t)sb.st_size, fd);
    if (!resp) {
        close(fd);
        http_error(r, 500, "internal", NULL, "out of memory");
        return;
    }
    MHD_add_response_header(resp, "Content-Type", "image/png");
    http_send(r, 200, resp);
}

void h_job_image(req_t *r) { send_png(r, RES_PNG); }
void h_job_heatmap(req_t *r) { send_png(r, RES_HEAT); }
