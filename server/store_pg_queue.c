/* store_pg_queue.c - the PostgreSQL back end's queue: claims with
 * FOR UPDATE SKIP LOCKED under leases in the database's clock, renewals,
 * expiry, lease-fenced history and final states with their blobs in one
 * commit (the rule: schema/README.md, "Leases and attempts"). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bvh_io.h"
#include "faultpt.h"
#include "png_out.h"
#include "store_pg.h"
#include "util.h"

/* One statement, one round trip, its own transaction: the next queued job
 * no other claim holds (SKIP LOCKED) by fair share (the group - batch or
 * single job - with the lowest ticket, its oldest job; a served batch takes
 * a new ticket), its lease, its run row, and a re-run's old history gone. */
static const char SQL_CLAIM[] =
    "WITH next AS (SELECT j.seq FROM jobs j LEFT JOIN batches b ON b.seq = j.batch_seq "
    "WHERE j.status = 'queued' ORDER BY COALESCE(b.turn, j.turn), j.seq LIMIT 1 "
    "FOR UPDATE OF j SKIP LOCKED), "
    "claimed AS (UPDATE jobs j SET status = 'running', started = " PG_NOW_MS ", "
    "attempts = j.attempts + 1, lease_owner = $1, lease_expires = " PG_NOW_MS " + $2::bigint, "
    "iteration = NULL, cost = NULL, seconds = NULL FROM next WHERE j.seq = next.seq "
    "RETURNING j.seq, j.id, j.mesh_id, j.params, j.cancel_requested, j.attempts, "
    "j.batch_seq), "
    "turn AS (UPDATE batches b SET turn = nextval('queue_turns') FROM claimed "
    "WHERE b.seq = claimed.batch_seq), "
    "run AS (INSERT INTO job_runs (job_seq, attempt, owner, started) "
    "SELECT seq, attempts, $1, " PG_NOW_MS " FROM claimed), "
    "old AS (DELETE FROM history h USING claimed WHERE h.job_seq = claimed.seq "
    "AND claimed.attempts > 1) "
    "SELECT * FROM claimed";
static const char SQL_UNCLAIM[] =
    "UPDATE jobs SET status = 'queued', started = NULL, attempts = attempts - 1, "
    "lease_owner = NULL, lease_expires = NULL WHERE seq = $1 AND attempts = $2 "
    "AND status = 'running'";
static const char SQL_RUN_DROP[] = "DELETE FROM job_runs WHERE job_seq = $1 AND attempt = $2";
static const char SQL_RENEW[] =
    "UPDATE jobs SET lease_expires = " PG_NOW_MS " + $3::bigint WHERE seq = $1 AND attempts = $2 "
    "AND status = 'running' RETURNING cancel_requested";
static const char SQL_EXPIRE[] =
    "WITH exp AS (SELECT seq, attempts, max_attempts FROM jobs WHERE status = 'running' "
    "AND lease_expires < " PG_NOW_MS " FOR UPDATE SKIP LOCKED), "
    "runs AS (UPDATE job_runs r SET ended = " PG_NOW_MS ", outcome = 'expired' FROM exp "
    "WHERE r.job_seq = exp.seq AND r.attempt = exp.attempts AND r.ended IS NULL) "
    "UPDATE jobs j SET "
    "status = CASE WHEN exp.attempts < exp.max_attempts THEN 'queued' ELSE 'interrupted' END, "
    "started = CASE WHEN exp.attempts < exp.max_attempts THEN NULL ELSE j.started END, "
    "finished = CASE WHEN exp.attempts < exp.max_attempts THEN NULL ELSE " PG_NOW_MS " END, "
    "error_code = CASE WHEN exp.attempts < exp.max_attempts THEN NULL ELSE 'interrupted' END, "
    "error_message = CASE WHEN exp.attempts < exp.max_attempts THEN NULL "
    "ELSE 'the daemon running the job stopped (its lease expired) and its attempts are used up' "
    "END, lease_owner = NULL, lease_expires = NULL FROM exp WHERE j.seq = exp.seq "
    "RETURNING j.status";
static const char SQL_HELD[] =
    "SELECT 1 FROM jobs WHERE seq = $1 AND attempts = $2 AND status = 'running' FOR UPDATE";
static const char SQL_PROGRESS[] =
    "UPDATE jobs SET iteration = $3, cost = $4, seconds = $5 WHERE seq = $1 AND attempts = $2 "
    "AND status = 'running'";
static const char SQL_HIST[] =
    "INSERT INTO history (job_seq, iteration, cost, seconds, moved) "
    "SELECT $1, * FROM unnest($2::bigint[], $3::float8[], $4::float8[], $5::bigint[]) "
    "ON CONFLICT DO NOTHING";
static const char SQL_FINISH[] =
    "UPDATE jobs SET status = $3, finished = " PG_NOW_MS ", result = $4, error_code = $5, "
    "error_message = $6, bvh_blob = $7, image_blob = $8, heatmap_blob = $9, "
    "heatmap0_blob = $10, lease_owner = NULL, lease_expires = NULL "
    "WHERE seq = $1 AND attempts = $2 AND status = 'running'";
static const char SQL_LAST[] =
    "UPDATE jobs SET iteration = $2, cost = $3, seconds = $4 WHERE seq = $1";
static const char SQL_RUN_END[] =
    "UPDATE job_runs SET ended = " PG_NOW_MS ", outcome = $3 WHERE job_seq = $1 AND attempt = $2 "
    "AND ended IS NULL";
static const char SQL_CANCEL_QUEUED[] =
    "UPDATE jobs SET status = 'cancelled', finished = " PG_NOW_MS ", cancel_requested = 1, "
    "error_code = 'cancelled', error_message = 'cancelled before it started' "
    "WHERE id = $1 AND status = 'queued'";
static const char SQL_CANCEL_RUNNING[] =
    "UPDATE jobs SET cancel_requested = 1 WHERE id = $1 AND status = 'running'";
static const char SQL_HIST_PAGE[] =
    "SELECT iteration, cost, seconds, moved FROM history WHERE job_seq = $1 AND iteration >= $2 "
    "ORDER BY iteration LIMIT $3";

static int lease_ms(const srv_t *s) { return (int)(s->cfg.lease_s * 1000); }

int pgq_claim(srv_t *s, claimed_job *j)
{
    memset(j, 0, sizeof *j);
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char ms[24];
    const char *vals[2] = {s->owner, pg_i64(ms, lease_ms(s))};
    PGresult *r = pg_exec(c, SQL_CLAIM, 2, vals, NULL, NULL, 0);
    if (!r)
        return -1;
    if (PQntuples(r) == 0) {
        PQclear(r);
        return 0;
    }
    j->seq = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
    snprintf(j->id, sizeof j->id, "%s", PQgetvalue(r, 0, 1));
    snprintf(j->mesh_id, sizeof j->mesh_id, "%s", PQgetvalue(r, 0, 2));
    j->params = strdup(PQgetvalue(r, 0, 3));
    j->cancel_requested = atoi(PQgetvalue(r, 0, 4));
    j->attempt = atoi(PQgetvalue(r, 0, 5));
    PQclear(r);
    if (!j->params) { /* claimed but cannot run it: put it back */
        pg_fail(SF_OTHER, "out of memory");
        pgq_unclaim(s, j);
        return -1;
    }
    faultpt("job_claimed");
    return 1;
}

int pgq_unclaim(srv_t *s, const claimed_job *j)
{
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return -1;
    char a[24], b[24];
    const char *v[2] = {pg_i64(a, j->seq), pg_i64(b, j->attempt)};
    if (pg_cmd(c, SQL_UNCLAIM, 2, v) < 0 || pg_cmd(c, SQL_RUN_DROP, 2, v) < 0 || pg_commit(c)) {
        pg_rollback(c);
        return -1;
    }
    return 0;
}

int pgq_renew(srv_t *s, const claimed_job *j, int *cancel)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char a[24], b[24], ms[24];
    const char *v[3] = {pg_i64(a, j->seq), pg_i64(b, j->attempt), pg_i64(ms, lease_ms(s))};
    long long flag;
    int held = pg_one_i64(c, SQL_RENEW, 3, v, &flag);
    if (held == 1)
        *cancel = (int)flag;
    return held;
}

int pgq_expire(srv_t *s, int *requeued, int *interrupted)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    PGresult *r = pg_exec(c, SQL_EXPIRE, 0, NULL, NULL, NULL, 0);
    if (!r)
        return -1;
    for (int i = 0; i < PQntuples(r); i++) {
        if (!strcmp(PQgetvalue(r, i, 0), "queued"))
            (*requeued)++;
        else
            (*interrupted)++;
    }
    PQclear(r);
    return 0;
}

/* Text array literals "{1,2,...}" of the rows' columns. */
typedef struct hist_arrays {
    char *it, *cost, *sec, *moved;
} hist_arrays;

static void arrays_free(hist_arrays *a)
{
    free(a->it);
    free(a->cost);
    free(a->sec);
    free(a->moved);
}

static int arrays_make(hist_arrays *a, const opt_progress *rows, size_t n)
{
    size_t cap = n * 26 + 3;
    a->it = malloc(cap), a->cost = malloc(cap), a->sec = malloc(cap), a->moved = malloc(cap);
    if (!a->it || !a->cost || !a->sec || !a->moved)
        return -1;
    size_t p[4] = {1, 1, 1, 1};
    a->it[0] = a->cost[0] = a->sec[0] = a->moved[0] = '{';
    for (size_t i = 0; i < n; i++) {
        const char *sep = i + 1 < n ? "," : "}";
        p[0] += (size_t)snprintf(a->it + p[0], cap - p[0], "%llu%s",
                                 (unsigned long long)rows[i].iteration, sep);
        p[1] += (size_t)snprintf(a->cost + p[1], cap - p[1], "%.17g%s", rows[i].cost, sep);
        p[2] += (size_t)snprintf(a->sec + p[2], cap - p[2], "%.17g%s", rows[i].seconds, sep);
        p[3] += (size_t)snprintf(a->moved + p[3], cap - p[3], "%llu%s",
                                 (unsigned long long)rows[i].moved, sep);
    }
    return 0;
}

static int insert_rows(pg_conn *c, int64_t seq, const opt_progress *rows, size_t n)
{
    if (!n)
        return 0;
    hist_arrays a = {0};
    int rc = -1;
    char sq[24];
    if (arrays_make(&a, rows, n) == 0) {
        const char *v[5] = {pg_i64(sq, seq), a.it, a.cost, a.sec, a.moved};
        rc = pg_cmd(c, SQL_HIST, 5, v) < 0 ? -1 : 0;
    } else {
        pg_fail(SF_OTHER, "out of memory");
    }
    arrays_free(&a);
    return rc;
}

static void progress_vals(char buf[3][32], const opt_progress *p)
{
    snprintf(buf[0], 32, "%llu", (unsigned long long)p->iteration);
    snprintf(buf[1], 32, "%.17g", p->cost);
    snprintf(buf[2], 32, "%.17g", p->seconds);
}

int pgq_write_history(srv_t *s, const claimed_job *j, const opt_progress *rows, size_t n)
{
    if (!n)
        return 0;
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return -1;
    char a[24], b[24], pv[3][32];
    progress_vals(pv, &rows[n - 1]);
    const char *v[5] = {pg_i64(a, j->seq), pg_i64(b, j->attempt), pv[0], pv[1], pv[2]};
    long held = pg_cmd(c, SQL_PROGRESS, 5, v);
    if (held == 0) { /* lease lost: the rows belong to no run */
        pg_rollback(c);
        return 0;
    }
    if (held < 0 || insert_rows(c, j->seq, rows, n) || (faultpt("history_tx"), pg_commit(c))) {
        pg_rollback(c);
        return -1;
    }
    return 0;
}

/* Writes one output blob; its id, or -1 (-2: the output cannot be encoded). */
static long long put_bvh(pg_conn *c, const job_outputs *o, char *err, size_t errlen)
{
    pg_blob_writer w;
    if (pg_blob_begin(&w, c))
        return -1;
    int rc = bvh_write_binary(o->tree, o->offset, pg_blob_write, &w, err, errlen);
    if (rc) {
        int db = w.failed;
        pg_blob_abort(&w);
        return db ? -1 : -2;
    }
    long long id = w.id;
    return pg_blob_end(&w) ? -1 : id;
}

static long long put_png(pg_conn *c, const image_rgb *img, char *err, size_t errlen)
{
    pg_blob_writer w;
    if (pg_blob_begin(&w, c))
        return -1;
    FILE *f = pg_blob_file(&w);
    int rc = f ? png_out_write(f, img, err, errlen) : -1;
    if (f && fclose(f))
        rc = -1;
    if (rc) {
        int db = w.failed;
        pg_blob_abort(&w);
        return db ? -1 : -2;
    }
    long long id = w.id;
    return pg_blob_end(&w) ? -1 : id;
}

int pgq_finish(srv_t *s, const claimed_job *j, const job_final *f, const job_outputs *o,
               char *err, size_t errlen)
{
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return -1;
    char a[24], b[24], ids[4][24];
    const char *key[2] = {pg_i64(a, j->seq), pg_i64(b, j->attempt)};
    PGresult *r = pg_exec(c, SQL_HELD, 2, key, NULL, NULL, 0);
    if (!r)
        goto fail;
    int held = PQntuples(r) > 0;
    PQclear(r);
    if (!held) { /* the lease expired: discard */
        pg_rollback(c);
        return 1;
    }
    const char *blob[4] = {NULL, NULL, NULL, NULL};
    if (o && o->tree) {
        long long id[4] = {put_bvh(c, o, err, errlen), 0, 0, 0};
        if (id[0] >= 0 && o->image)
            id[1] = put_png(c, o->image, err, errlen);
        if (id[0] >= 0 && id[1] >= 0 && o->heatmap)
            id[2] = put_png(c, o->heatmap, err, errlen);
        if (id[0] >= 0 && id[1] >= 0 && id[2] >= 0 && o->heatmap_before)
            id[3] = put_png(c, o->heatmap_before, err, errlen);
        for (int k = 0; k < 4; k++) {
            if (id[k] == -2) { /* not a database failure: the job fails */
                pg_rollback(c);
                return -2;
            }
            if (id[k] < 0)
                goto fail;
            if (id[k] > 0)
                blob[k] = pg_i64(ids[k], id[k]);
        }
    }
    const char *v[10] = {key[0], key[1], f->status, f->result, f->error_code, f->error_message,
                         blob[0], blob[1], blob[2], blob[3]};
    if (pg_cmd(c, SQL_FINISH, 10, v) != 1 || insert_rows(c, j->seq, f->rows, f->nrows))
        goto fail;
    if (f->has_progress) {
        char pv[3][32];
        progress_vals(pv, &f->progress);
        const char *lv[4] = {key[0], pv[0], pv[1], pv[2]};
        if (pg_cmd(c, SQL_LAST, 4, lv) < 0)
            goto fail;
    }
    const char *rv[3] = {key[0], key[1], f->status};
    if (pg_cmd(c, SQL_RUN_END, 3, rv) < 0 || (faultpt("finish_tx"), pg_commit(c)))
        goto fail;
    return 0;
fail:
    pg_rollback(c);
    return -1;
}

int pgq_cancel(srv_t *s, const char *id)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    long n = pg_cmd(c, SQL_CANCEL_QUEUED, 1, v);
    if (n < 0)
        return -1;
    if (n > 0)
        return 1;
    n = pg_cmd(c, SQL_CANCEL_RUNNING, 1, v);
    return n < 0 ? -1 : n > 0 ? 2 : 0;
}

int pgq_history(srv_t *s, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
                void *ctx, uint64_t *got)
{
    *got = 0;
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char a[24], b[24], l[24];
    const char *v[3] = {pg_i64(a, seq), pg_i64(b, (long long)from),
                        pg_i64(l, limit > (uint64_t)INT64_MAX ? INT64_MAX : (long long)limit)};
    PGresult *r = pg_exec(c, SQL_HIST_PAGE, 3, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int rc = 0;
    for (int i = 0; i < PQntuples(r) && !rc; i++) {
        opt_progress p;
        p.iteration = strtoull(PQgetvalue(r, i, 0), NULL, 10);
        p.cost = strtod(PQgetvalue(r, i, 1), NULL);
        p.seconds = strtod(PQgetvalue(r, i, 2), NULL);
        p.moved = strtoull(PQgetvalue(r, i, 3), NULL, 10);
        (*got)++;
        rc = fn(ctx, &p) ? -1 : 0;
    }
    PQclear(r);
    return rc;
}
