/* store_pg_batch.c - the PostgreSQL back end's batches and idempotency keys
 * (see store_pg.h; the tables are schema/pg/003_batches.sql). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "meshstore.h"
#include "store_pg.h"
#include "util.h"

static const char SQL_IDEM_LOCK[] = "SELECT pg_advisory_xact_lock(hashtext('idem:' || $1))";
static const char SQL_IDEM_GET[] =
    "SELECT fingerprint, target FROM idempotency_keys WHERE kind = $1 AND key = $2";
static const char SQL_IDEM_PUT[] =
    "INSERT INTO idempotency_keys (kind, key, fingerprint, target, created) "
    "VALUES ($1, $2, $3, $4, " PG_NOW_MS ")";
/* FOR SHARE: a concurrent DELETE of the mesh waits for this commit */
static const char SQL_MESH_SHARE[] = "SELECT 1 FROM meshes WHERE id = $1 FOR SHARE";
static const char SQL_DONE_SAME[] =
    "SELECT seq FROM jobs WHERE mesh_id = $1 AND status = 'done' AND params = $2 "
    "ORDER BY seq DESC LIMIT 1";
static const char SQL_BATCH_INSERT[] =
    "INSERT INTO batches (id, request, limits, total, created, turn) "
    "VALUES ($1, $2, $3, $4, " PG_NOW_MS ", nextval('queue_turns')) RETURNING seq";
static const char SQL_JOB_INSERT[] =
    "INSERT INTO jobs (id, mesh_id, status, params, limits, clamped, created, max_attempts, "
    "batch_seq) VALUES ($1, $2, 'queued', $3, $4, $5, " PG_NOW_MS ", $6, $7) RETURNING seq";
static const char SQL_MEMBER_INSERT[] =
    "INSERT INTO batch_jobs (batch_seq, pos, job_seq) VALUES ($1, $2, $3)";
#define BATCH_COLS "seq, id, request, limits, total, created, cancel_requested"
static const char SQL_BATCH_GET[] = "SELECT " BATCH_COLS " FROM batches WHERE id = $1";
static const char SQL_BATCH_SEQ[] = "SELECT seq FROM batches WHERE id = $1";
static const char SQL_BATCH_LIST[] =
    "SELECT " BATCH_COLS " FROM batches WHERE seq > $1 ORDER BY seq LIMIT $2";
static const char SQL_COUNTS[] =
    "SELECT j.status, count(*) FROM batch_jobs m JOIN jobs j ON j.seq = m.job_seq "
    "WHERE m.batch_seq = $1 GROUP BY j.status";
static const char SQL_TIMES[] =
    "SELECT min(started), max(finished), count(finished - started), "
    "COALESCE(sum(finished - started), 0) FROM jobs WHERE batch_seq = $1";
static const char SQL_MEMBERS[] =
    "SELECT " PG_JOB_COLS ", ms.name FROM batch_jobs m JOIN jobs ON jobs.seq = m.job_seq "
    "LEFT JOIN meshes ms ON ms.id = jobs.mesh_id WHERE m.batch_seq = $1 ORDER BY m.pos";
static const char SQL_FLAG[] = "UPDATE batches SET cancel_requested = 1 WHERE seq = $1";
static const char SQL_CANCEL_QUEUED[] =
    "UPDATE jobs SET status = 'cancelled', finished = " PG_NOW_MS ", cancel_requested = 1, "
    "error_code = 'cancelled', error_message = 'cancelled before it started (batch cancelled)' "
    "WHERE batch_seq = $1 AND status = 'queued'";
static const char SQL_CANCEL_RUNNING[] =
    "UPDATE jobs SET cancel_requested = 1 WHERE batch_seq = $1 AND status = 'running'";
static const char SQL_GROUPS[] =
    "SELECT b.id, count(*) FROM jobs j LEFT JOIN batches b ON b.seq = j.batch_seq "
    "WHERE j.status = 'queued' GROUP BY j.batch_seq, b.id "
    "ORDER BY j.batch_seq IS NOT NULL, min(COALESCE(b.turn, j.turn)) LIMIT $1";

int pg_idem_check(pg_conn *c, const char *kind, const char *key, const char *fp,
                  char target[ID_BUF])
{
    const char *lk[1] = {key};
    PGresult *r = pg_exec(c, SQL_IDEM_LOCK, 1, lk, NULL, NULL, 0);
    if (!r)
        return -1;
    PQclear(r);
    const char *v[2] = {kind, key};
    if (!(r = pg_exec(c, SQL_IDEM_GET, 2, v, NULL, NULL, 0)))
        return -1;
    int out = 0;
    if (PQntuples(r) > 0) {
        snprintf(target, ID_BUF, "%s", PQgetvalue(r, 0, 1));
        out = strcmp(PQgetvalue(r, 0, 0), fp) ? 2 : 1;
    }
    PQclear(r);
    return out;
}

int pg_idem_put(pg_conn *c, const char *kind, const char *key, const char *fp,
                const char *target)
{
    const char *v[4] = {kind, key, fp, target};
    return pg_cmd(c, SQL_IDEM_PUT, 4, v) == 1 ? 0 : -1;
}

/* Inside the transaction. 0, 1 replayed, -1 with e (status 0: database). */
static int submit_tx(pg_conn *c, const batch_new *n, char id[ID_BUF], store_err *e)
{
    if (n->idem_key) {
        int k = pg_idem_check(c, "batch", n->idem_key, n->fingerprint, id);
        if (k == 1)
            return 1;
        if (k == 2)
            return store_seterr(e, 422, "idempotency_key_reused", "Idempotency-Key",
                                "this Idempotency-Key was used for another request (batch %s)",
                                id);
        if (k < 0)
            return -1;
    }
    long long *reuse = calloc(n->n ? n->n : 1, sizeof *reuse);
    if (!reuse)
        return store_seterr(e, 500, "internal", NULL, "out of memory");
    int rc = -1;
    size_t fresh = 0;
    for (size_t i = 0; i < n->n; i++) {
        const batch_item *it = &n->items[i];
        long long one;
        const char *v[2] = {it->mesh_id, it->params};
        int ex = pg_one_i64(c, SQL_MESH_SHARE, 1, v, &one);
        if (ex < 0)
            goto out;
        if (!ex) {
            char f[40];
            snprintf(f, sizeof f, "mesh_ids[%zu]", i);
            store_seterr(e, 422, "mesh_not_found", f, "no mesh with id '%s' (mesh_ids[%zu])",
                         it->mesh_id, i);
            goto out;
        }
        if (n->skip_done && pg_one_i64(c, SQL_DONE_SAME, 2, v, &reuse[i]) < 0)
            goto out;
        fresh += reuse[i] == 0;
    }
    long long queued = 0;
    if (pg_queued_locked(c, &queued))
        goto out;
    if ((unsigned long long)queued + fresh > n->max_queue) {
        store_seterr(e, 429, "queue_full",
                     NULL, "the batch's %zu new jobs do not fit in the queue (%lld queued, "
                           "--max-queue %u); retry later",
                     fresh, queued, n->max_queue);
        goto out;
    }
    char total[24], bseq_s[24], ma[24];
    long long bseq;
    if (util_new_id('b', id))
        goto out;
    const char *bv[4] = {id, n->request, n->limits, pg_i64(total, (long long)n->n)};
    if (pg_one_i64(c, SQL_BATCH_INSERT, 4, bv, &bseq) != 1)
        goto out;
    pg_i64(bseq_s, bseq);
    pg_i64(ma, n->max_attempts);
    for (size_t i = 0; i < n->n; i++) {
        long long jseq = reuse[i];
        if (!jseq) {
            char jid[ID_BUF];
            const batch_item *it = &n->items[i];
            if (util_new_id('j', jid))
                goto out;
            const char *jv[7] = {jid, it->mesh_id, it->params, n->limits, it->clamped, ma,
                                 bseq_s};
            if (pg_one_i64(c, SQL_JOB_INSERT, 7, jv, &jseq) != 1)
                goto out;
        }
        char pos[24], js[24];
        const char *mv[3] = {bseq_s, pg_i64(pos, (long long)i), pg_i64(js, jseq)};
        if (pg_cmd(c, SQL_MEMBER_INSERT, 3, mv) != 1)
            goto out;
    }
    if (n->idem_key && pg_idem_put(c, "batch", n->idem_key, n->fingerprint, id))
        goto out;
    rc = 0;
out:
    free(reuse);
    return rc;
}

int pgb_submit(srv_t *s, const batch_new *n, char id[ID_BUF], int *replayed, store_err *e)
{
    *replayed = 0;
    memset(e, 0, sizeof *e);
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return pg_store_fail(e);
    int rc = submit_tx(c, n, id, e);
    if (rc == 1) {
        pg_rollback(c);
        *replayed = 1;
        return 0;
    }
    if (rc == 0 && pg_commit(c) == 0)
        return 0;
    pg_rollback(c);
    return e->status ? -1 : pg_store_fail(e);
}

static void batch_from(const PGresult *r, int row, batch_row *b)
{
    memset(b, 0, sizeof *b);
    b->seq = pg_col_i64(r, row, 0);
    snprintf(b->id, sizeof b->id, "%s", PQgetvalue(r, row, 1));
    b->request = pg_col_dup(r, row, 2);
    b->limits = pg_col_dup(r, row, 3);
    b->total = pg_col_i64(r, row, 4);
    b->created = pg_col_i64(r, row, 5);
    b->cancel_requested = (int)pg_col_i64(r, row, 6);
}

static int fill_stats(pg_conn *c, batch_row *b)
{
    char sq[24];
    const char *v[1] = {pg_i64(sq, b->seq)};
    PGresult *r = pg_exec(c, SQL_COUNTS, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    for (int i = 0; i < PQntuples(r); i++)
        for (int k = 0; k < JOB_STATE_COUNT; k++)
            if (!strcmp(PQgetvalue(r, i, 0), job_state_name(k)))
                b->counts[k] = pg_col_i64(r, i, 1);
    PQclear(r);
    if (!(r = pg_exec(c, SQL_TIMES, 1, v, NULL, NULL, 0)))
        return -1;
    if (PQntuples(r) > 0) {
        b->first_started = pg_col_i64(r, 0, 0);
        b->last_finished = pg_col_i64(r, 0, 1);
        b->ran = pg_col_i64(r, 0, 2);
        b->run_seconds = (double)pg_col_i64(r, 0, 3) / 1000.0;
    }
    PQclear(r);
    return 0;
}

int pgb_get(srv_t *s, const char *id, batch_row *b)
{
    memset(b, 0, sizeof *b);
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    PGresult *r = pg_exec(c, SQL_BATCH_GET, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int found = PQntuples(r) > 0;
    if (found)
        batch_from(r, 0, b);
    PQclear(r);
    if (found && fill_stats(c, b)) {
        batch_row_free(b);
        return -1;
    }
    return found;
}

int64_t pgb_seq(srv_t *s, const char *id)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    long long seq;
    return pg_one_i64(c, SQL_BATCH_SEQ, 1, v, &seq) < 0 ? -1 : seq;
}

int pgb_list(srv_t *s, int64_t after_seq, int limit, batch_each_fn fn, void *ctx, int *more)
{
    *more = 0;
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char a[24], l[24];
    const char *v[2] = {pg_i64(a, after_seq), pg_i64(l, limit + 1)};
    PGresult *r = pg_exec(c, SQL_BATCH_LIST, 2, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int n = PQntuples(r), bad = 0;
    *more = n > limit;
    for (int i = 0; i < n && i < limit && !bad; i++) {
        batch_row b;
        batch_from(r, i, &b);
        bad = fill_stats(c, &b);
        if (!bad)
            fn(ctx, &b);
        batch_row_free(&b);
    }
    PQclear(r);
    return bad ? -1 : 0;
}

int pgb_members(srv_t *s, int64_t seq, member_fn fn, void *ctx)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char sq[24];
    const char *v[1] = {pg_i64(sq, seq)};
    PGresult *r = pg_exec(c, SQL_MEMBERS, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int stop = 0;
    for (int i = 0; i < PQntuples(r) && !stop; i++) {
        job_row j;
        pg_row_to_job(r, i, &j);
        const char *name = pg_col(r, i, PG_JOB_NCOLS);
        stop = fn(ctx, &j, name ? name : "");
        job_row_free(&j);
    }
    PQclear(r);
    return stop ? -1 : 0;
}

int pgb_cancel(srv_t *s, int64_t seq, int64_t *cancelled, int64_t *flagged)
{
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return -1;
    char sq[24];
    const char *v[1] = {pg_i64(sq, seq)};
    long q = -1, f = -1;
    if (pg_cmd(c, SQL_FLAG, 1, v) < 0 || (q = pg_cmd(c, SQL_CANCEL_QUEUED, 1, v)) < 0 ||
        (f = pg_cmd(c, SQL_CANCEL_RUNNING, 1, v)) < 0 || pg_commit(c)) {
        pg_rollback(c);
        return -1;
    }
    *cancelled = q;
    *flagged = f;
    return 0;
}

int pgb_queued_groups(srv_t *s, int limit, queued_fn fn, void *ctx)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char l[24];
    const char *v[1] = {pg_i64(l, limit)};
    PGresult *r = pg_exec(c, SQL_GROUPS, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    for (int i = 0; i < PQntuples(r); i++)
        fn(ctx, pg_col(r, i, 0), pg_col_i64(r, i, 1));
    PQclear(r);
    return 0;
}
