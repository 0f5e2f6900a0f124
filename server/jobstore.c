/* jobstore.c - job rows and the API's job object (see jobstore.h). */
#include "jobstore.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_util.h"
#include "running.h"

#define JOB_COLS                                                                          \
    "seq, id, mesh_id, status, params, limits, clamped, result, error_code, "           \
    "error_message, created, started, finished, cancel_requested, iteration, cost, "    \
    "seconds, bvh_file, image_file, heatmap_file"

static const char SQL_GET[] = "SELECT " JOB_COLS " FROM jobs WHERE id = ?1";
static const char SQL_INSERT[] =
    "INSERT INTO jobs (id, mesh_id, status, params, limits, clamped, created) "
    "VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6)";
static const char SQL_COUNT[] = "SELECT count(*) FROM jobs WHERE status = ?1";
static const char SQL_IN_USE[] =
    "SELECT 1 FROM jobs WHERE mesh_id = ?1 AND status IN ('queued', 'running') LIMIT 1";

static char *dup_col(sqlite3_stmt *st, int col)
{
    const unsigned char *t = sqlite3_column_text(st, col);
    return t ? strdup((const char *)t) : NULL;
}

static void copy_col(char *dst, size_t len, sqlite3_stmt *st, int col)
{
    const unsigned char *t = sqlite3_column_text(st, col);
    snprintf(dst, len, "%s", t ? (const char *)t : "");
}

void job_row_free(job_row *j)
{
    free(j->params);
    free(j->limits);
    free(j->clamped);
    free(j->result);
    free(j->error_code);
    free(j->error_message);
    memset(j, 0, sizeof *j);
}

static void row_from_stmt(sqlite3_stmt *st, job_row *j)
{
    memset(j, 0, sizeof *j);
    j->seq = sqlite3_column_int64(st, 0);
    copy_col(j->id, sizeof j->id, st, 1);
    copy_col(j->mesh_id, sizeof j->mesh_id, st, 2);
    copy_col(j->status, sizeof j->status, st, 3);
    j->params = dup_col(st, 4);
    j->limits = dup_col(st, 5);
    j->clamped = dup_col(st, 6);
    j->result = dup_col(st, 7);
    j->error_code = dup_col(st, 8);
    j->error_message = dup_col(st, 9);
    j->created = sqlite3_column_int64(st, 10);
    j->started = sqlite3_column_int64(st, 11);
    j->finished = sqlite3_column_int64(st, 12);
    j->cancel_requested = sqlite3_column_int(st, 13);
    j->has_progress = sqlite3_column_type(st, 14) != SQLITE_NULL;
    j->iteration = sqlite3_column_int64(st, 14);
    j->cost = sqlite3_column_double(st, 15);
    j->seconds = sqlite3_column_double(st, 16);
    j->bvh_file = sqlite3_column_int(st, 17);
    j->image_file = sqlite3_column_int(st, 18);
    j->heatmap_file = sqlite3_column_int(st, 19);
}

int jobstore_get(db_conn *c, const char *id, job_row *j)
{
    memset(j, 0, sizeof *j);
    sqlite3_stmt *st = db_prep(c, SQL_GET);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    if (rc == SQLITE_ROW)
        row_from_stmt(st, j);
    sqlite3_reset(st);
    return rc == SQLITE_ROW ? 1 : rc == SQLITE_DONE ? 0 : -1;
}

static const char SQL_SEQ[] = "SELECT seq FROM jobs WHERE id = ?1";
/* One constant statement per filter combination, so each can use its index. */
static const char SQL_LIST_ALL[] =
    "SELECT " JOB_COLS " FROM jobs WHERE seq > ?3 ORDER BY seq LIMIT ?4";
static const char SQL_LIST_STATUS[] =
    "SELECT " JOB_COLS " FROM jobs WHERE status = ?1 AND seq > ?3 ORDER BY seq LIMIT ?4";
static const char SQL_LIST_MESH[] =
    "SELECT " JOB_COLS " FROM jobs WHERE mesh_id = ?2 AND seq > ?3 ORDER BY seq LIMIT ?4";
static const char SQL_LIST_BOTH[] = "SELECT " JOB_COLS
                                    " FROM jobs WHERE status = ?1 AND mesh_id = ?2 AND seq > ?3 "
                                    "ORDER BY seq LIMIT ?4";

int64_t jobstore_seq(db_conn *c, const char *id)
{
    sqlite3_stmt *st = db_prep(c, SQL_SEQ);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    int64_t v = rc == SQLITE_ROW ? sqlite3_column_int64(st, 0) : rc == SQLITE_DONE ? 0 : -1;
    sqlite3_reset(st);
    return v;
}

int jobstore_list(srv_t *s, db_conn *c, const char *status, const char *mesh_id,
                  int64_t after_seq, int limit, cJSON *arr, int *more)
{
    const char *sql = status && mesh_id ? SQL_LIST_BOTH
                      : status          ? SQL_LIST_STATUS
                      : mesh_id         ? SQL_LIST_MESH
                                        : SQL_LIST_ALL;
    sqlite3_stmt *st = db_prep(c, sql);
    if (!st)
        return -1;
    if (status)
        sqlite3_bind_text(st, 1, status, -1, SQLITE_TRANSIENT);
    if (mesh_id)
        sqlite3_bind_text(st, 2, mesh_id, -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 3, after_seq);
    sqlite3_bind_int(st, 4, limit + 1);
    int n = 0, rc;
    *more = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == limit) {
            *more = 1;
            break;
        }
        job_row j;
        row_from_stmt(st, &j);
        cJSON_AddItemToArray(arr, jobstore_json(s, &j));
        job_row_free(&j);
        n++;
    }
    sqlite3_reset(st);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : -1;
}

static void add_time(cJSON *o, const char *key, int64_t ms)
{
    if (!ms) {
        cJSON_AddNullToObject(o, key);
        return;
    }
    char ts[32];
    util_iso8601(ms, ts, sizeof ts);
    cJSON_AddStringToObject(o, key, ts);
}

static void add_parsed(cJSON *o, const char *key, const char *text)
{
    cJSON *v = text ? json_parse_trusted(text) : NULL;
    if (v)
        cJSON_AddItemToObject(o, key, v);
    else
        cJSON_AddNullToObject(o, key);
}

static void add_link(cJSON *links, const char *key, const char *id, const char *suffix)
{
    char url[96];
    snprintf(url, sizeof url, "/v1/jobs/%s%s", id, suffix);
    cJSON_AddStringToObject(links, key, url);
}

cJSON *jobstore_json(srv_t *s, const job_row *j)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON_AddStringToObject(o, "id", j->id);
    cJSON_AddStringToObject(o, "status", j->status);
    cJSON_AddStringToObject(o, "mesh_id", j->mesh_id);
    add_parsed(o, "params", j->params);
    add_parsed(o, "limits", j->limits);
    add_parsed(o, "clamped", j->clamped);

    opt_progress live;
    int have = 0;
    if (!strcmp(j->status, "running") && running_get_progress(s->running, j->id, &live))
        have = 1;
    if (have || j->has_progress) {
        cJSON *p = cJSON_AddObjectToObject(o, "progress");
        cJSON_AddNumberToObject(p, "iteration", have ? (double)live.iteration : (double)j->iteration);
        cJSON_AddNumberToObject(p, "cost", have ? live.cost : j->cost);
        cJSON_AddNumberToObject(p, "seconds", have ? live.seconds : j->seconds);
    } else {
        cJSON_AddNullToObject(o, "progress");
    }
    add_parsed(o, "result", j->result);
    if (j->error_code) {
        cJSON *e = cJSON_AddObjectToObject(o, "error");
        cJSON_AddStringToObject(e, "code", j->error_code);
        cJSON_AddStringToObject(e, "message", j->error_message ? j->error_message : "");
    } else {
        cJSON_AddNullToObject(o, "error");
    }
    add_time(o, "created", j->created);
    add_time(o, "started", j->started);
    add_time(o, "finished", j->finished);
    cJSON_AddBoolToObject(o, "cancel_requested", j->cancel_requested);

    cJSON *l = cJSON_AddObjectToObject(o, "links");
    add_link(l, "self", j->id, "");
    add_link(l, "history", j->id, "/history");
    if (j->bvh_file)
        add_link(l, "bvh", j->id, "/bvh");
    if (j->result && strstr(j->result, "\"render\""))
        add_link(l, "render", j->id, "/render");
    if (j->image_file)
        add_link(l, "image", j->id, "/image.png");
    if (j->heatmap_file)
        add_link(l, "heatmap", j->id, "/heatmap.png");
    return o;
}

int jobstore_insert(db_conn *c, const char *id, const char *mesh_id, const char *params,
                    const char *limits, const char *clamped, int64_t created)
{
    sqlite3_stmt *st = db_prep(c, SQL_INSERT);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 2, mesh_id, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 3, params, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 4, limits, -1, SQLITE_TRANSIENT);
    sqlite3_bind_text(st, 5, clamped, -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 6, created);
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}

int64_t jobstore_count_status(db_conn *c, const char *status)
{
    sqlite3_stmt *st = db_prep(c, SQL_COUNT);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, status, -1, SQLITE_TRANSIENT);
    int64_t n = sqlite3_step(st) == SQLITE_ROW ? sqlite3_column_int64(st, 0) : -1;
    sqlite3_reset(st);
    return n;
}

int jobstore_mesh_in_use(db_conn *c, const char *mesh_id)
{
    sqlite3_stmt *st = db_prep(c, SQL_IN_USE);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, mesh_id, -1, SQLITE_TRANSIENT);
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_ROW ? 1 : rc == SQLITE_DONE ? 0 : -1;
}

int jobstore_is_final(const char *status)
{
    return strcmp(status, "queued") && strcmp(status, "running");
}
