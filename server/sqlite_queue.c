/* sqlite_queue.c - the SQLite back end's queue in the jobs table: claims
 * under leases, batched history writes, final states, cancel flags, expiry
 * (see sqlite_store.h and the lease rule in store.h / README).
 *
 * Every write of a claimed job is fenced by its lease: it names the job's
 * seq and the attempt number it claimed, and changes nothing once the job
 * is no longer running under that attempt. One daemon owns a SQLite data
 * directory (main.c locks it), so a lease is held exactly as long as its
 * owner is this process: renewal only reads the cancel flag (no write every
 * heartbeat), and every lease of another owner (a daemon that died) is
 * expired - at start, or as soon as a write is possible again. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "faultpt.h"
#include "sqlite_store.h"

/* fair share: the group (batch, or single job) with the lowest ticket, its oldest job */
static const char SQL_NEXT[] =
    "SELECT j.seq, j.id, j.mesh_id, j.params, j.cancel_requested, j.attempts, j.batch_seq "
    "FROM jobs j LEFT JOIN batches b ON b.seq = j.batch_seq WHERE j.status = 'queued' "
    "ORDER BY COALESCE(b.turn, j.turn), j.seq LIMIT 1";
/* a served batch goes to the end of the line: the newest ticket */
static const char SQL_BATCH_TURN[] =
    "UPDATE batches SET turn = (SELECT n FROM queue_turns WHERE id = 1) WHERE seq = ?1";
static const char SQL_START[] =
    "UPDATE jobs SET status = 'running', started = ?2, attempts = attempts + 1, "
    "lease_owner = ?3, lease_expires = ?4, iteration = NULL, cost = NULL, seconds = NULL "
    "WHERE seq = ?1 AND status = 'queued'";
static const char SQL_CLEAR_HISTORY[] = "DELETE FROM history WHERE job_seq = ?1";
static const char SQL_RUN_BEGIN[] =
    "INSERT INTO job_runs (job_seq, attempt, owner, started) VALUES (?1, ?2, ?3, ?4)";
static const char SQL_RUN_END[] =
    "UPDATE job_runs SET ended = ?3, outcome = ?4 WHERE job_seq = ?1 AND attempt = ?2 "
    "AND ended IS NULL";
static const char SQL_RUN_DROP[] = "DELETE FROM job_runs WHERE job_seq = ?1 AND attempt = ?2";
static const char SQL_UNCLAIM[] =
    "UPDATE jobs SET status = 'queued', started = NULL, attempts = attempts - 1, "
    "lease_owner = NULL, lease_expires = NULL WHERE seq = ?1 AND attempts = ?2 "
    "AND status = 'running'";
static const char SQL_RENEW[] =
    "SELECT cancel_requested FROM jobs WHERE seq = ?1 AND attempts = ?2 AND status = 'running' "
    "AND lease_owner = ?3";
static const char SQL_HIST[] =
    "INSERT OR IGNORE INTO history (job_seq, iteration, cost, seconds, moved) "
    "VALUES (?1, ?2, ?3, ?4, ?5)";
static const char SQL_PROGRESS[] =
    "UPDATE jobs SET iteration = ?3, cost = ?4, seconds = ?5 WHERE seq = ?1 "
    "AND attempts = ?2 AND status = 'running'";
static const char SQL_FINISH[] =
    "UPDATE jobs SET status = ?3, finished = ?4, result = ?5, error_code = ?6, "
    "error_message = ?7, bvh_file = ?8, image_file = ?9, heatmap_file = ?10, "
    "heatmap0_file = ?11, lease_owner = NULL, lease_expires = NULL "
    "WHERE seq = ?1 AND attempts = ?2 AND status = 'running'";
static const char SQL_CANCEL_QUEUED[] =
    "UPDATE jobs SET status = 'cancelled', finished = ?2, cancel_requested = 1, "
    "error_code = 'cancelled', error_message = 'cancelled before it started' "
    "WHERE id = ?1 AND status = 'queued'";
static const char SQL_CANCEL_RUNNING[] =
    "UPDATE jobs SET cancel_requested = 1 WHERE id = ?1 AND status = 'running'";
/* a running job's lease is expired when this process does not own it */
#define EXPIRED "status = 'running' AND (lease_owner IS NULL OR lease_owner <> ?1)"
static const char SQL_ANY_EXPIRED[] = "SELECT 1 FROM jobs WHERE " EXPIRED " LIMIT 1";
static const char SQL_EXPIRE_RUNS[] =
    "UPDATE job_runs SET ended = ?2, outcome = 'expired' WHERE ended IS NULL AND "
    "(job_seq, attempt) IN (SELECT seq, attempts FROM jobs WHERE " EXPIRED ")";
static const char SQL_EXPIRE_REQUEUE[] =
    "UPDATE jobs SET status = 'queued', started = NULL, lease_owner = NULL, "
    "lease_expires = NULL WHERE " EXPIRED " AND attempts < max_attempts";
static const char SQL_EXPIRE_INTERRUPT[] =
    "UPDATE jobs SET status = 'interrupted', finished = ?2, error_code = 'interrupted', "
    "error_message = 'the daemon stopped while the job was running', "
    "lease_owner = NULL, lease_expires = NULL WHERE " EXPIRED;
static const char SQL_HIST_PAGE[] =
    "SELECT iteration, cost, seconds, moved FROM history WHERE job_seq = ?1 AND iteration >= ?2 "
    "ORDER BY iteration LIMIT ?3";

static int64_t lease_end(const srv_t *s) { return util_now_ms() + (int64_t)(s->cfg.lease_s * 1000); }

static int run_end(db_conn *c, const claimed_job *j, const char *outcome)
{
    return db_exec(c, SQL_RUN_END,
                   DB_VALS(DB_INT(j->seq), DB_INT(j->attempt), DB_INT(util_now_ms()),
                           DB_TEXT(outcome)));
}

int sq_queue_claim(srv_t *s, db_conn *c, claimed_job *j)
{
    memset(j, 0, sizeof *j);
    if (db_begin(c))
        return -1;
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_NEXT, NULL, 0, &st);
    if (rc == 0) {
        db_rollback(c);
        return 0;
    }
    if (rc < 0)
        goto fail;
    j->seq = sqlite3_column_int64(st, 0);
    db_col_copy(j->id, sizeof j->id, st, 1);
    db_col_copy(j->mesh_id, sizeof j->mesh_id, st, 2);
    const unsigned char *p = sqlite3_column_text(st, 3);
    j->params = strdup(p ? (const char *)p : "{}");
    j->cancel_requested = sqlite3_column_int(st, 4);
    j->attempt = sqlite3_column_int(st, 5) + 1;
    int64_t batch_seq = sqlite3_column_int64(st, 6);
    sqlite3_reset(st);
    if (!j->params)
        goto fail;
    int64_t now = util_now_ms();
    if (db_exec(c, SQL_START,
                DB_VALS(DB_INT(j->seq), DB_INT(now), DB_TEXT(s->owner), DB_INT(lease_end(s)))))
        goto fail;
    if (batch_seq &&
        (sq_queue_ticket(c) || db_exec(c, SQL_BATCH_TURN, DB_VALS(DB_INT(batch_seq)))))
        goto fail;
    /* a re-run starts a new history */
    if (j->attempt > 1 && db_exec(c, SQL_CLEAR_HISTORY, DB_VALS(DB_INT(j->seq))))
        goto fail;
    if (db_exec(c, SQL_RUN_BEGIN,
                DB_VALS(DB_INT(j->seq), DB_INT(j->attempt), DB_TEXT(s->owner), DB_INT(now))) ||
        db_commit(c))
        goto fail;
    faultpt("job_claimed");
    return 1;
fail:
    db_rollback(c);
    free(j->params);
    j->params = NULL;
    return -1;
}

int sq_queue_unclaim(db_conn *c, const claimed_job *j)
{
    if (db_begin(c))
        return -1;
    if (db_exec(c, SQL_UNCLAIM, DB_VALS(DB_INT(j->seq), DB_INT(j->attempt))) ||
        db_exec(c, SQL_RUN_DROP, DB_VALS(DB_INT(j->seq), DB_INT(j->attempt))) || db_commit(c))
        goto fail;
    return 0;
fail:
    db_rollback(c);
    return -1;
}

int sq_queue_renew(srv_t *s, db_conn *c, const claimed_job *j, int *cancel)
{
    int64_t flag;
    int rc = db_int(c, SQL_RENEW, DB_VALS(DB_INT(j->seq), DB_INT(j->attempt), DB_TEXT(s->owner)),
                    &flag);
    if (rc == 1)
        *cancel = (int)flag;
    return rc;
}

int sq_queue_expire(srv_t *s, db_conn *c, int *requeued, int *interrupted)
{
    /* a read first: no write (and no write lock) when no lease expired */
    int64_t one;
    int rc = db_int(c, SQL_ANY_EXPIRED, DB_VALS(DB_TEXT(s->owner)), &one);
    if (rc <= 0)
        return rc;
    if (db_begin(c))
        return -1;
    int64_t now = util_now_ms();
    if (db_exec(c, SQL_EXPIRE_RUNS, DB_VALS(DB_TEXT(s->owner), DB_INT(now))) ||
        db_exec(c, SQL_EXPIRE_REQUEUE, DB_VALS(DB_TEXT(s->owner))))
        goto fail;
    int rq = sqlite3_changes(db_handle(c));
    if (db_exec(c, SQL_EXPIRE_INTERRUPT, DB_VALS(DB_TEXT(s->owner), DB_INT(now))))
        goto fail;
    int in = sqlite3_changes(db_handle(c));
    if (db_commit(c))
        goto fail;
    *requeued += rq;
    *interrupted += in;
    return 0;
fail:
    db_rollback(c);
    return -1;
}

static int insert_rows(db_conn *c, int64_t seq, const opt_progress *rows, size_t n)
{
    if (!n)
        return 0;
    for (size_t i = 0; i < n; i++)
        if (db_exec(c, SQL_HIST,
                    DB_VALS(DB_INT(seq), DB_INT(rows[i].iteration), DB_REAL(rows[i].cost),
                            DB_REAL(rows[i].seconds), DB_INT(rows[i].moved))))
            return -1;
    return 0;
}

/* 1 set, 0 the lease is gone, -1 error. */
static int set_progress(db_conn *c, const claimed_job *j, const opt_progress *p)
{
    if (db_exec(c, SQL_PROGRESS,
                DB_VALS(DB_INT(j->seq), DB_INT(j->attempt), DB_INT(p->iteration),
                        DB_REAL(p->cost), DB_REAL(p->seconds))))
        return -1;
    return sqlite3_changes(db_handle(c)) > 0;
}

int sq_queue_write_history(db_conn *c, const claimed_job *j, const opt_progress *rows,
                           size_t n)
{
    if (!n)
        return 0;
    if (db_begin(c))
        return -1;
    int held = set_progress(c, j, &rows[n - 1]);
    if (held == 0) { /* lease lost: the rows belong to no run */
        db_rollback(c);
        return 0;
    }
    if (held < 0 || insert_rows(c, j->seq, rows, n) || (faultpt("history_tx"), db_commit(c))) {
        db_rollback(c);
        return -1;
    }
    return 0;
}

int sq_queue_finish(db_conn *c, const claimed_job *j, const job_final *f, int bvh, int image,
                    int heatmap, int heatmap0)
{
    if (db_begin(c))
        return -1;
    if (db_exec(c, SQL_FINISH,
                DB_VALS(DB_INT(j->seq), DB_INT(j->attempt), DB_TEXT(f->status),
                        DB_INT(util_now_ms()), DB_TEXT(f->result), DB_TEXT(f->error_code),
                        DB_TEXT(f->error_message), DB_INT(bvh), DB_INT(image), DB_INT(heatmap),
                        DB_INT(heatmap0))))
        goto fail;
    if (sqlite3_changes(db_handle(c)) == 0) { /* the lease expired: discard */
        db_rollback(c);
        return 1;
    }
    if (insert_rows(c, j->seq, f->rows, f->nrows))
        goto fail;
    /* the row is final now: write the progress columns directly */
    static const char SQL_LAST[] =
        "UPDATE jobs SET iteration = ?2, cost = ?3, seconds = ?4 WHERE seq = ?1";
    if (f->has_progress &&
        db_exec(c, SQL_LAST,
                DB_VALS(DB_INT(j->seq), DB_INT(f->progress.iteration),
                        DB_REAL(f->progress.cost), DB_REAL(f->progress.seconds))))
        goto fail;
    if (run_end(c, j, f->status) || (faultpt("finish_tx"), db_commit(c)))
        goto fail;
    return 0;
fail:
    util_log("db: finishing job %lld: %s", (long long)j->seq, sqlite3_errmsg(db_handle(c)));
    db_rollback(c);
    return -1;
}

int sq_queue_cancel(db_conn *c, const char *id)
{
    if (db_exec(c, SQL_CANCEL_QUEUED, DB_VALS(DB_TEXT(id), DB_INT(util_now_ms()))))
        return -1;
    if (sqlite3_changes(db_handle(c)) > 0)
        return 1;
    if (db_exec(c, SQL_CANCEL_RUNNING, DB_VALS(DB_TEXT(id))))
        return -1;
    return sqlite3_changes(db_handle(c)) > 0 ? 2 : 0;
}

int sq_history(db_conn *c, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
               void *ctx, uint64_t *got)
{
    *got = 0;
    uint64_t most = limit > (uint64_t)INT64_MAX ? (uint64_t)INT64_MAX : limit;
    sqlite3_stmt *st = db_bind(c, SQL_HIST_PAGE, DB_VALS(DB_INT(seq), DB_INT(from), DB_INT(most)));
    if (!st)
        return -1;
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        opt_progress p;
        memset(&p, 0, sizeof p);
        p.iteration = (uint64_t)sqlite3_column_int64(st, 0);
        p.cost = sqlite3_column_double(st, 1);
        p.seconds = sqlite3_column_double(st, 2);
        p.moved = (uint64_t)sqlite3_column_int64(st, 3);
        (*got)++;
        if (fn(ctx, &p)) {
            sqlite3_reset(st);
            return -1;
        }
    }
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}
