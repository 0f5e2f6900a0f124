/* sqlite_jobs.c - the SQLite back end's job rows (see sqlite_store.h). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sqlite_store.h"

#define JOB_COLS SQ_JOB_COLS

static const char SQL_GET[] = "SELECT " JOB_COLS " FROM jobs WHERE jobs.id = ?1";
/* a single job (?8 = 1) has the current fair-share ticket, a batch's job its batch's */
static const char SQL_INSERT[] =
    "INSERT INTO jobs (id, mesh_id, status, params, limits, clamped, created, max_attempts, "
    "batch_seq, turn) VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7, ?9, CASE WHEN ?8 THEN "
    "(SELECT n FROM queue_turns WHERE id = 1) END)";
static const char SQL_COUNT[] = "SELECT count(*) FROM jobs WHERE status = ?1";
static const char SQL_IN_USE[] =
    "SELECT 1 FROM jobs WHERE mesh_id = ?1 AND status IN ('queued', 'running') LIMIT 1";

static void row_from_stmt(sqlite3_stmt *st, job_row *j)
{
    memset(j, 0, sizeof *j);
    j->seq = sqlite3_column_int64(st, 0);
    db_col_copy(j->id, sizeof j->id, st, 1);
    db_col_copy(j->mesh_id, sizeof j->mesh_id, st, 2);
    db_col_copy(j->status, sizeof j->status, st, 3);
    j->params = db_col_dup(st, 4);
    j->limits = db_col_dup(st, 5);
    j->clamped = db_col_dup(st, 6);
    j->result = db_col_dup(st, 7);
    j->error_code = db_col_dup(st, 8);
    j->error_message = db_col_dup(st, 9);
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
    j->attempts = sqlite3_column_int(st, 20);
    j->max_attempts = sqlite3_column_int(st, 21);
    db_col_copy(j->batch_id, sizeof j->batch_id, st, 22);
    j->heatmap0_file = sqlite3_column_int(st, 23);
}

void sq_job_row(sqlite3_stmt *st, job_row *j) { row_from_stmt(st, j); }

int sq_job_get(db_conn *c, const char *id, job_row *j)
{
    memset(j, 0, sizeof *j);
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_GET, DB_VALS(DB_TEXT(id)), &st);
    if (rc == 1) {
        row_from_stmt(st, j);
        sqlite3_reset(st);
    }
    return rc;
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

int64_t sq_job_seq(db_conn *c, const char *id)
{
    int64_t v;
    return db_int(c, SQL_SEQ, DB_VALS(DB_TEXT(id)), &v) < 0 ? -1 : v;
}

int sq_job_list(db_conn *c, const char *status, const char *mesh_id, int64_t after_seq,
                int limit, job_each_fn fn, void *ctx, int *more)
{
    const char *sql = status && mesh_id ? SQL_LIST_BOTH
                      : status          ? SQL_LIST_STATUS
                      : mesh_id         ? SQL_LIST_MESH
                                        : SQL_LIST_ALL;
    sqlite3_stmt *st = db_bind(c, sql, DB_VALS(DB_TEXT(status), DB_TEXT(mesh_id),
                                                DB_INT(after_seq), DB_INT(limit + 1)));
    if (!st)
        return -1;
    int n = 0, rc;
    *more = 0;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == limit) {
            *more = 1;
            break;
        }
        job_row j;
        row_from_stmt(st, &j);
        fn(ctx, &j);
        job_row_free(&j);
        n++;
    }
    sqlite3_reset(st);
    return rc == SQLITE_ROW || rc == SQLITE_DONE ? 0 : -1;
}

static const char SQL_TICKET[] = "UPDATE queue_turns SET n = n + 1 WHERE id = 1";

int sq_queue_ticket(db_conn *c)
{
    return db_exec(c, SQL_TICKET, NULL, 0);
}

int sq_job_insert(db_conn *c, const char *id, const char *mesh_id, const char *params,
                  const char *limits, const char *clamped, int max_attempts, int64_t created,
                  int64_t batch_seq)
{
    db_val batch = batch_seq ? DB_INT(batch_seq) : DB_TEXT(NULL);
    return db_exec(c, SQL_INSERT,
                   DB_VALS(DB_TEXT(id), DB_TEXT(mesh_id), DB_TEXT(params), DB_TEXT(limits),
                           DB_TEXT(clamped), DB_INT(created), DB_INT(max_attempts),
                           DB_INT(batch_seq == 0), batch));
}

int64_t sq_job_count_status(db_conn *c, const char *status)
{
    int64_t n;
    return db_int(c, SQL_COUNT, DB_VALS(DB_TEXT(status)), &n) == 1 ? n : -1;
}

int sq_job_mesh_in_use(db_conn *c, const char *mesh_id)
{
    int64_t one;
    return db_int(c, SQL_IN_USE, DB_VALS(DB_TEXT(mesh_id)), &one);
}


static const char SQL_BY_STATUS[] = "SELECT status, count(*) FROM jobs GROUP BY status";

int sq_job_counts(db_conn *c, int64_t counts[JOB_STATE_COUNT])
{
    memset(counts, 0, JOB_STATE_COUNT * sizeof *counts);
    sqlite3_stmt *st = db_prep(c, SQL_BY_STATUS);
    return st ? sq_state_counts(st, counts) : -1;
}

int sq_state_counts(sqlite3_stmt *st, int64_t counts[JOB_STATE_COUNT])
{
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        const char *name = (const char *)sqlite3_column_text(st, 0);
        for (int i = 0; i < JOB_STATE_COUNT; i++)
            if (name && !strcmp(name, job_state_name(i)))
                counts[i] = sqlite3_column_int64(st, 1);
    }
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}
