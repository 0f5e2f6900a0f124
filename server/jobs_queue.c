/* jobs_queue.c - the queue in the jobs table (see jobs_queue.h). */
#include "jobs_queue.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "faultpt.h"

static const char SQL_NEXT[] =
    "SELECT seq, id, mesh_id, params, cancel_requested FROM jobs WHERE status = 'queued' "
    "ORDER BY seq LIMIT 1";
static const char SQL_START[] =
    "UPDATE jobs SET status = 'running', started = ?2 WHERE seq = ?1 AND status = 'queued'";
static const char SQL_UNCLAIM[] =
    "UPDATE jobs SET status = 'queued', started = NULL WHERE seq = ?1 AND status = 'running'";
static const char SQL_HIST[] =
    "INSERT OR IGNORE INTO history (job_seq, iteration, cost, seconds, moved) "
    "VALUES (?1, ?2, ?3, ?4, ?5)";
static const char SQL_PROGRESS[] =
    "UPDATE jobs SET iteration = ?2, cost = ?3, seconds = ?4 WHERE seq = ?1";
static const char SQL_FINISH[] =
    "UPDATE jobs SET status = ?2, finished = ?3, result = ?4, error_code = ?5, "
    "error_message = ?6, bvh_file = ?7, image_file = ?8, heatmap_file = ?9 WHERE seq = ?1";
static const char SQL_CANCEL_FLAG[] = "SELECT cancel_requested FROM jobs WHERE seq = ?1";
static const char SQL_CANCEL_QUEUED[] =
    "UPDATE jobs SET status = 'cancelled', finished = ?2, cancel_requested = 1, "
    "error_code = 'cancelled', error_message = 'cancelled before it started' "
    "WHERE id = ?1 AND status = 'queued'";
static const char SQL_CANCEL_RUNNING[] =
    "UPDATE jobs SET cancel_requested = 1 WHERE id = ?1 AND status = 'running'";
static const char SQL_RECOVER[] =
    "UPDATE jobs SET status = 'interrupted', finished = ?1, error_code = 'interrupted', "
    "error_message = 'the daemon stopped while the job was running' WHERE status = 'running'";

static int step_done(sqlite3_stmt *st)
{
    int rc = sqlite3_step(st);
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}

int queue_claim(db_conn *c, claimed_job *j)
{
    memset(j, 0, sizeof *j);
    if (db_begin(c))
        return -1;
    sqlite3_stmt *st = db_prep(c, SQL_NEXT);
    if (!st)
        goto fail;
    int rc = sqlite3_step(st);
    if (rc == SQLITE_DONE) {
        sqlite3_reset(st);
        db_rollback(c);
        return 0;
    }
    if (rc != SQLITE_ROW) {
        sqlite3_reset(st);
        goto fail;
    }
    j->seq = sqlite3_column_int64(st, 0);
    snprintf(j->id, sizeof j->id, "%s", (const char *)sqlite3_column_text(st, 1));
    snprintf(j->mesh_id, sizeof j->mesh_id, "%s", (const char *)sqlite3_column_text(st, 2));
    const unsigned char *p = sqlite3_column_text(st, 3);
    j->params = strdup(p ? (const char *)p : "{}");
    j->cancel_requested = sqlite3_column_int(st, 4);
    sqlite3_reset(st);
    if (!j->params)
        goto fail;
    st = db_prep(c, SQL_START);
    if (!st)
        goto fail;
    sqlite3_bind_int64(st, 1, j->seq);
    sqlite3_bind_int64(st, 2, util_now_ms());
    if (step_done(st) || db_commit(c))
        goto fail;
    faultpt("job_claimed");
    return 1;
fail:
    db_rollback(c);
    free(j->params);
    j->params = NULL;
    return -1;
}

int queue_unclaim(db_conn *c, int64_t seq)
{
    sqlite3_stmt *st = db_prep(c, SQL_UNCLAIM);
    if (!st)
        return -1;
    sqlite3_bind_int64(st, 1, seq);
    return step_done(st);
}

static int insert_rows(db_conn *c, int64_t seq, const opt_progress *rows, size_t n)
{
    if (!n)
        return 0;
    sqlite3_stmt *st = db_prep(c, SQL_HIST);
    if (!st)
        return -1;
    for (size_t i = 0; i < n; i++) {
        sqlite3_bind_int64(st, 1, seq);
        sqlite3_bind_int64(st, 2, (sqlite3_int64)rows[i].iteration);
        sqlite3_bind_double(st, 3, rows[i].cost);
        sqlite3_bind_double(st, 4, rows[i].seconds);
        sqlite3_bind_int64(st, 5, (sqlite3_int64)rows[i].moved);
        if (step_done(st))
            return -1;
    }
    return 0;
}

static int set_progress(db_conn *c, int64_t seq, const opt_progress *p)
{
    sqlite3_stmt *st = db_prep(c, SQL_PROGRESS);
    if (!st)
        return -1;
    sqlite3_bind_int64(st, 1, seq);
    sqlite3_bind_int64(st, 2, (sqlite3_int64)p->iteration);
    sqlite3_bind_double(st, 3, p->cost);
    sqlite3_bind_double(st, 4, p->seconds);
    return step_done(st);
}

int queue_write_history(db_conn *c, int64_t seq, const opt_progress *rows, size_t n)
{
    if (!n)
        return 0;
    if (db_begin(c))
        return -1;
    if (insert_rows(c, seq, rows, n) || set_progress(c, seq, &rows[n - 1]) ||
        (faultpt("history_tx"), db_commit(c))) {
        db_rollback(c);
        return -1;
    }
    return 0;
}

static void bind_text_or_null(sqlite3_stmt *st, int i, const char *v)
{
    if (v)
        sqlite3_bind_text(st, i, v, -1, SQLITE_TRANSIENT);
    else
        sqlite3_bind_null(st, i);
}

int queue_finish(db_conn *c, int64_t seq, const job_final *f)
{
    if (db_begin(c))
        return -1;
    if (insert_rows(c, seq, f->rows, f->nrows))
        goto fail;
    if (f->has_progress && set_progress(c, seq, &f->progress))
        goto fail;
    sqlite3_stmt *st = db_prep(c, SQL_FINISH);
    if (!st)
        goto fail;
    sqlite3_bind_int64(st, 1, seq);
    sqlite3_bind_text(st, 2, f->status, -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 3, util_now_ms());
    bind_text_or_null(st, 4, f->result);
    bind_text_or_null(st, 5, f->error_code);
    bind_text_or_null(st, 6, f->error_message);
    sqlite3_bind_int(st, 7, f->bvh_file);
    sqlite3_bind_int(st, 8, f->image_file);
    sqlite3_bind_int(st, 9, f->heatmap_file);
    if (step_done(st) || (faultpt("finish_tx"), db_commit(c)))
        goto fail;
    return 0;
fail:
    util_log("db: finishing job %lld: %s", (long long)seq, sqlite3_errmsg(db_handle(c)));
    db_rollback(c);
    return -1;
}

int queue_cancel_requested(db_conn *c, int64_t seq)
{
    sqlite3_stmt *st = db_prep(c, SQL_CANCEL_FLAG);
    if (!st)
        return 0;
    sqlite3_bind_int64(st, 1, seq);
    int v = sqlite3_step(st) == SQLITE_ROW ? sqlite3_column_int(st, 0) : 0;
    sqlite3_reset(st);
    return v;
}

int queue_cancel(db_conn *c, const char *id)
{
    sqlite3_stmt *st = db_prep(c, SQL_CANCEL_QUEUED);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    sqlite3_bind_int64(st, 2, util_now_ms());
    if (step_done(st))
        return -1;
    if (sqlite3_changes(db_handle(c)) > 0)
        return 1;
    st = db_prep(c, SQL_CANCEL_RUNNING);
    if (!st)
        return -1;
    sqlite3_bind_text(st, 1, id, -1, SQLITE_TRANSIENT);
    if (step_done(st))
        return -1;
    return sqlite3_changes(db_handle(c)) > 0 ? 2 : 0;
}

int queue_recover(db_conn *c)
{
    sqlite3_stmt *st = db_prep(c, SQL_RECOVER);
    if (!st)
        return -1;
    sqlite3_bind_int64(st, 1, util_now_ms());
    if (step_done(st))
        return -1;
    return sqlite3_changes(db_handle(c));
}
