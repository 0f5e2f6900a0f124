/* sqlite_batches.c - the SQLite back end's batches and idempotency keys
 * (see sqlite_store.h; the tables are schema/migrations/003_batches.sql). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "meshstore.h"
#include "sqlite_store.h"

static const char SQL_IDEM_GET[] =
    "SELECT fingerprint, target FROM idempotency_keys WHERE kind = ?1 AND key = ?2";
static const char SQL_IDEM_PUT[] =
    "INSERT INTO idempotency_keys (kind, key, fingerprint, target, created) "
    "VALUES (?1, ?2, ?3, ?4, ?5)";
static const char SQL_MESH_EXISTS[] = "SELECT 1 FROM meshes WHERE id = ?1";
static const char SQL_DONE_SAME[] =
    "SELECT seq FROM jobs WHERE mesh_id = ?1 AND status = 'done' AND params = ?2 "
    "ORDER BY seq DESC LIMIT 1";
static const char SQL_QUEUED[] = "SELECT count(*) FROM jobs WHERE status = 'queued'";
static const char SQL_BATCH_INSERT[] =
    "INSERT INTO batches (id, request, limits, total, created, turn) "
    "VALUES (?1, ?2, ?3, ?4, ?5, (SELECT n FROM queue_turns WHERE id = 1))";
static const char SQL_MEMBER_INSERT[] =
    "INSERT INTO batch_jobs (batch_seq, pos, job_seq) VALUES (?1, ?2, ?3)";
#define BATCH_COLS "seq, id, request, limits, total, created, cancel_requested"
static const char SQL_BATCH_GET[] = "SELECT " BATCH_COLS " FROM batches WHERE id = ?1";
static const char SQL_BATCH_SEQ[] = "SELECT seq FROM batches WHERE id = ?1";
static const char SQL_BATCH_LIST[] =
    "SELECT " BATCH_COLS " FROM batches WHERE seq > ?1 ORDER BY seq LIMIT ?2";
static const char SQL_COUNTS[] =
    "SELECT j.status, count(*) FROM batch_jobs m JOIN jobs j ON j.seq = m.job_seq "
    "WHERE m.batch_seq = ?1 GROUP BY j.status";
/* the batch's own runs (reused members ran before it) */
static const char SQL_TIMES[] =
    "SELECT min(started), max(finished), count(finished - started), "
    "total(finished - started) FROM jobs WHERE batch_seq = ?1";
static const char SQL_MEMBERS[] =
    "SELECT " SQ_JOB_COLS ", ms.name FROM batch_jobs m JOIN jobs ON jobs.seq = m.job_seq "
    "LEFT JOIN meshes ms ON ms.id = jobs.mesh_id WHERE m.batch_seq = ?1 ORDER BY m.pos";
static const char SQL_FLAG[] = "UPDATE batches SET cancel_requested = 1 WHERE seq = ?1";
static const char SQL_CANCEL_QUEUED[] =
    "UPDATE jobs SET status = 'cancelled', finished = ?2, cancel_requested = 1, "
    "error_code = 'cancelled', error_message = 'cancelled before it started (batch cancelled)' "
    "WHERE batch_seq = ?1 AND status = 'queued'";
static const char SQL_CANCEL_RUNNING[] =
    "UPDATE jobs SET cancel_requested = 1 WHERE batch_seq = ?1 AND status = 'running'";
static const char SQL_GROUPS[] =
    "SELECT b.id, count(*) FROM jobs j LEFT JOIN batches b ON b.seq = j.batch_seq "
    "WHERE j.status = 'queued' GROUP BY j.batch_seq "
    "ORDER BY j.batch_seq IS NOT NULL, min(COALESCE(b.turn, j.turn)) "
    "LIMIT ?1";

int sq_idem_check(db_conn *c, const char *kind, const char *key, const char *fp,
                  char target[ID_BUF])
{
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_IDEM_GET, DB_VALS(DB_TEXT(kind), DB_TEXT(key)), &st);
    if (rc != 1)
        return rc;
    const char *f = (const char *)sqlite3_column_text(st, 0);
    const char *t = (const char *)sqlite3_column_text(st, 1);
    snprintf(target, ID_BUF, "%s", t ? t : "");
    int out = f && !strcmp(f, fp) ? 1 : 2;
    sqlite3_reset(st);
    return out;
}

int sq_idem_put(db_conn *c, const char *kind, const char *key, const char *fp,
                const char *target)
{
    return db_exec(c, SQL_IDEM_PUT,
                   DB_VALS(DB_TEXT(kind), DB_TEXT(key), DB_TEXT(fp), DB_TEXT(target),
                           DB_INT(util_now_ms())));
}

/* 1 exists, 0 not, -1 error. */
static int mesh_exists(db_conn *c, const char *id)
{
    int64_t one;
    return db_int(c, SQL_MESH_EXISTS, DB_VALS(DB_TEXT(id)), &one);
}

/* seq of a done job of the mesh with exactly these parameters, 0 none, -1. */
static int64_t done_same(db_conn *c, const batch_item *it)
{
    int64_t v;
    return db_int(c, SQL_DONE_SAME, DB_VALS(DB_TEXT(it->mesh_id), DB_TEXT(it->params)), &v) < 0
               ? -1
               : v;
}

static int add_member(db_conn *c, int64_t bseq, size_t pos, int64_t jseq)
{
    return db_exec(c, SQL_MEMBER_INSERT, DB_VALS(DB_INT(bseq), DB_INT(pos), DB_INT(jseq)));
}

/* Checks and inserts inside the caller's transaction. 0, 1 replayed (id set),
 * -1 with e (e->status 0: a database failure). */
static int submit_tx(db_conn *c, const batch_new *n, char id[ID_BUF], store_err *e)
{
    if (n->idem_key) {
        int k = sq_idem_check(c, "batch", n->idem_key, n->fingerprint, id);
        if (k == 1)
            return 1;
        if (k == 2)
            return store_seterr(e, 422, "idempotency_key_reused", "Idempotency-Key",
                                "this Idempotency-Key was used for another request (batch %s)",
                                id);
        if (k < 0)
            return -1;
    }
    int64_t *reuse = calloc(n->n ? n->n : 1, sizeof *reuse);
    if (!reuse)
        return store_seterr(e, 500, "internal", NULL, "out of memory");
    int rc = -1;
    size_t fresh = 0;
    for (size_t i = 0; i < n->n; i++) {
        int ex = mesh_exists(c, n->items[i].mesh_id);
        if (ex < 0)
            goto out;
        if (!ex) {
            char f[40];
            snprintf(f, sizeof f, "mesh_ids[%zu]", i);
            store_seterr(e, 422, "mesh_not_found", f, "no mesh with id '%s' (mesh_ids[%zu])",
                         n->items[i].mesh_id, i);
            goto out;
        }
        if (n->skip_done && (reuse[i] = done_same(c, &n->items[i])) < 0)
            goto out;
        fresh += reuse[i] == 0;
    }
    int64_t queued;
    if (db_int(c, SQL_QUEUED, NULL, 0, &queued) != 1)
        goto out;
    if ((uint64_t)queued + fresh > n->max_queue) {
        store_seterr(e, 429, "queue_full",
                     NULL, "the batch's %zu new jobs do not fit in the queue (%lld queued, "
                           "--max-queue %u); retry later",
                     fresh, (long long)queued, n->max_queue);
        goto out;
    }
    int64_t now = util_now_ms();
    if (util_new_id('b', id) || sq_queue_ticket(c) ||
        db_exec(c, SQL_BATCH_INSERT,
                DB_VALS(DB_TEXT(id), DB_TEXT(n->request), DB_TEXT(n->limits), DB_INT(n->n),
                        DB_INT(now))))
        goto out;
    int64_t bseq = sqlite3_last_insert_rowid(db_handle(c));
    for (size_t i = 0; i < n->n; i++) {
        int64_t jseq = reuse[i];
        if (!jseq) {
            char jid[ID_BUF];
            const batch_item *it = &n->items[i];
            if (util_new_id('j', jid) || sq_job_insert(c, jid, it->mesh_id, it->params, n->limits,
                                                       it->clamped, n->max_attempts, now, bseq))
                goto out;
            jseq = sqlite3_last_insert_rowid(db_handle(c));
        }
        if (add_member(c, bseq, i, jseq))
            goto out;
    }
    if (n->idem_key && sq_idem_put(c, "batch", n->idem_key, n->fingerprint, id))
        goto out;
    rc = 0;
out:
    free(reuse);
    return rc;
}

int sq_batch_submit(db_conn *c, const batch_new *n, char id[ID_BUF], int *replayed,
                    store_err *e)
{
    *replayed = 0;
    memset(e, 0, sizeof *e);
    if (db_begin(c))
        return -1;
    int rc = submit_tx(c, n, id, e);
    if (rc == 1) {
        db_rollback(c);
        *replayed = 1;
        return 0;
    }
    if (rc == 0 && db_commit(c) == 0)
        return 0;
    db_rollback(c);
    return -1; /* e->status 0: the caller reports the database failure */
}

static void batch_from_stmt(sqlite3_stmt *st, batch_row *b)
{
    memset(b, 0, sizeof *b);
    b->seq = sqlite3_column_int64(st, 0);
    db_col_copy(b->id, sizeof b->id, st, 1);
    b->request = db_col_dup(st, 2);
    b->limits = db_col_dup(st, 3);
    b->total = sqlite3_column_int64(st, 4);
    b->created = sqlite3_column_int64(st, 5);
    b->cancel_requested = sqlite3_column_int(st, 6);
}

/* Counts and times of b (seq set). 0 or -1. */
static int fill_stats(db_conn *c, batch_row *b)
{
    sqlite3_stmt *st = db_bind(c, SQL_COUNTS, DB_VALS(DB_INT(b->seq)));
    if (!st || sq_state_counts(st, b->counts) ||
        db_row(c, SQL_TIMES, DB_VALS(DB_INT(b->seq)), &st) != 1)
        return -1;
    b->first_started = sqlite3_column_int64(st, 0);
    b->last_finished = sqlite3_column_int64(st, 1);
    b->ran = sqlite3_column_int64(st, 2);
    b->run_seconds = sqlite3_column_double(st, 3) / 1000.0;
    sqlite3_reset(st);
    return 0;
}

int sq_batch_get(db_conn *c, const char *id, batch_row *b)
{
    memset(b, 0, sizeof *b);
    sqlite3_stmt *st;
    int rc = db_row(c, SQL_BATCH_GET, DB_VALS(DB_TEXT(id)), &st);
    if (rc != 1)
        return rc;
    batch_from_stmt(st, b);
    sqlite3_reset(st);
    if (fill_stats(c, b)) {
        batch_row_free(b);
        return -1;
    }
    return 1;
}

int64_t sq_batch_seq(db_conn *c, const char *id)
{
    int64_t v;
    return db_int(c, SQL_BATCH_SEQ, DB_VALS(DB_TEXT(id)), &v) < 0 ? -1 : v;
}

int sq_batch_list(db_conn *c, int64_t after_seq, int limit, batch_each_fn fn, void *ctx,
                  int *more)
{
    *more = 0;
    batch_row *rows = calloc((size_t)limit + 1, sizeof *rows);
    sqlite3_stmt *st =
        rows ? db_bind(c, SQL_BATCH_LIST, DB_VALS(DB_INT(after_seq), DB_INT(limit + 1))) : NULL;
    if (!st) {
        free(rows);
        return -1;
    }
    int n = 0, rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        if (n == limit) {
            *more = 1;
            break;
        }
        batch_from_stmt(st, &rows[n++]);
    }
    sqlite3_reset(st);
    int bad = rc != SQLITE_ROW && rc != SQLITE_DONE;
    for (int i = 0; i < n; i++) {
        if (!bad && fill_stats(c, &rows[i]))
            bad = 1;
        if (!bad)
            fn(ctx, &rows[i]);
        batch_row_free(&rows[i]);
    }
    free(rows);
    return bad ? -1 : 0;
}

int sq_batch_members(db_conn *c, int64_t seq, member_fn fn, void *ctx)
{
    sqlite3_stmt *st = db_bind(c, SQL_MEMBERS, DB_VALS(DB_INT(seq)));
    if (!st)
        return -1;
    int rc, stop = 0;
    while (!stop && (rc = sqlite3_step(st)) == SQLITE_ROW) {
        job_row j;
        sq_job_row(st, &j);
        const unsigned char *name = sqlite3_column_text(st, SQ_JOB_NCOLS);
        stop = fn(ctx, &j, name ? (const char *)name : "");
        job_row_free(&j);
    }
    sqlite3_reset(st);
    return stop || rc != SQLITE_DONE ? -1 : 0;
}

int sq_batch_cancel(db_conn *c, int64_t seq, int64_t *cancelled, int64_t *flagged)
{
    if (db_begin(c))
        return -1;
    if (db_exec(c, SQL_FLAG, DB_VALS(DB_INT(seq))) ||
        db_exec(c, SQL_CANCEL_QUEUED, DB_VALS(DB_INT(seq), DB_INT(util_now_ms()))))
        goto fail;
    *cancelled = sqlite3_changes(db_handle(c));
    if (db_exec(c, SQL_CANCEL_RUNNING, DB_VALS(DB_INT(seq))))
        goto fail;
    *flagged = sqlite3_changes(db_handle(c));
    if (db_commit(c))
        goto fail;
    return 0;
fail:
    db_rollback(c);
    return -1;
}

int sq_queued_groups(db_conn *c, int limit, queued_fn fn, void *ctx)
{
    sqlite3_stmt *st = db_bind(c, SQL_GROUPS, DB_VALS(DB_INT(limit)));
    if (!st)
        return -1;
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
        const unsigned char *b = sqlite3_column_text(st, 0);
        fn(ctx, b ? (const char *)b : NULL, sqlite3_column_int64(st, 1));
    }
    sqlite3_reset(st);
    return rc == SQLITE_DONE ? 0 : -1;
}
