/* store_pg.c - the PostgreSQL back end of store.h (--db URI): every row and
 * every blob in the database, so any number of daemons on any hosts share
 * the queue, the meshes and the results (pg.c: connections; store_pg_blob.c:
 * blobs; store_pg_queue.c: claims and leases). --data holds only uploads in
 * flight and a worker's copy of the mesh it loads. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "faultpt.h"
#include "meshstore.h"
#include "store_pg.h"

#define MESH_COLS                                                                            \
    "id, sha256, format, name, bytes, triangles, vertices, degenerate, lo_x, lo_y, lo_z, " \
    "hi_x, hi_y, hi_z, created"
#define JOB_COLS PG_JOB_COLS

static const char SQL_MESH_BY_ID[] = "SELECT " MESH_COLS " FROM meshes WHERE id = $1";
static const char SQL_MESH_BY_SHA[] = "SELECT " MESH_COLS " FROM meshes WHERE sha256 = $1";
static const char SQL_MESH_SHARE[] = "SELECT " MESH_COLS " FROM meshes WHERE id = $1 FOR SHARE";
static const char SQL_MESH_SEQ[] = "SELECT seq FROM meshes WHERE id = $1";
static const char SQL_MESH_LIST[] =
    "SELECT " MESH_COLS " FROM meshes WHERE seq > $1 ORDER BY seq LIMIT $2";
static const char SQL_MESH_LOCK[] = "SELECT pg_advisory_xact_lock(hashtext($1))";
static const char SQL_MESH_INSERT[] =
    "INSERT INTO meshes (" MESH_COLS ", blob_id) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, "
    "$10, $11, $12, $13, $14, " PG_NOW_MS ", $15) RETURNING created";
static const char SQL_MESH_FOR_DELETE[] =
    "SELECT " MESH_COLS ", blob_id FROM meshes WHERE id = $1 FOR UPDATE";
static const char SQL_MESH_DELETE[] = "DELETE FROM meshes WHERE id = $1";
static const char SQL_BLOB_DELETE[] = "DELETE FROM blobs WHERE id = $1";
static const char SQL_MESH_BLOB[] = "SELECT blob_id FROM meshes WHERE id = $1";
static const char SQL_IN_USE[] =
    "SELECT 1 FROM jobs WHERE mesh_id = $1 AND status IN ('queued', 'running') LIMIT 1";
static const char SQL_JOB_GET[] = "SELECT " JOB_COLS " FROM jobs WHERE jobs.id = $1";
static const char SQL_JOB_SEQ[] = "SELECT seq FROM jobs WHERE id = $1";
static const char SQL_JOB_INSERT[] =
    "INSERT INTO jobs (id, mesh_id, status, params, limits, clamped, created, max_attempts, "
    "turn) VALUES ($1, $2, 'queued', $3, $4, $5, " PG_NOW_MS ", $6, "
    "(SELECT last_value FROM queue_turns))";
static const char SQL_QUEUED[] = "SELECT count(*) FROM jobs WHERE status = 'queued'";
/* the queue's submit lock (pg_advisory_xact_lock keys: pg.c SCHEMA_LOCK_KEY,
 * hashtext() of mesh and idempotency keys) */
static const char SQL_QUEUE_LOCK[] = "SELECT pg_advisory_xact_lock(727274141)";
static const char SQL_COUNTS[] = "SELECT status, count(*) FROM jobs GROUP BY status";
/* every parameter is used: filters first, then the cursor and the limit */
static const char SQL_LIST_ALL[] =
    "SELECT " JOB_COLS " FROM jobs WHERE seq > $1 ORDER BY seq LIMIT $2";
static const char SQL_LIST_STATUS[] =
    "SELECT " JOB_COLS " FROM jobs WHERE status = $1 AND seq > $2 ORDER BY seq LIMIT $3";
static const char SQL_LIST_MESH[] =
    "SELECT " JOB_COLS " FROM jobs WHERE mesh_id = $1 AND seq > $2 ORDER BY seq LIMIT $3";
static const char SQL_LIST_BOTH[] = "SELECT " JOB_COLS
                                    " FROM jobs WHERE status = $1 AND mesh_id = $2 AND seq > $3 "
                                    "ORDER BY seq LIMIT $4";
static const char SQL_RESULT_BLOB[] =
    "SELECT b.id, b.bytes FROM jobs j JOIN blobs b ON b.id = CASE $2::int WHEN 0 THEN j.bvh_blob "
    "WHEN 1 THEN j.image_blob WHEN 2 THEN j.heatmap_blob ELSE j.heatmap0_blob END "
    "WHERE j.id = $1";

static void row_to_mesh(const PGresult *r, int row, mesh_info *mi)
{
    memset(mi, 0, sizeof *mi);
    pg_col_copy(mi->id, sizeof mi->id, r, row, 0);
    pg_col_copy(mi->sha256, sizeof mi->sha256, r, row, 1);
    pg_col_copy(mi->format, sizeof mi->format, r, row, 2);
    pg_col_copy(mi->name, sizeof mi->name, r, row, 3);
    mi->bytes = (uint64_t)pg_col_i64(r, row, 4);
    mi->triangles = (uint32_t)pg_col_i64(r, row, 5);
    mi->vertices = (uint32_t)pg_col_i64(r, row, 6);
    mi->degenerate = (uint32_t)pg_col_i64(r, row, 7);
    for (int k = 0; k < 3; k++) {
        mi->lo[k] = pg_col_f64(r, row, 8 + k);
        mi->hi[k] = pg_col_f64(r, row, 11 + k);
    }
    mi->created = pg_col_i64(r, row, 14);
}

void pg_row_to_job(const PGresult *r, int row, job_row *j)
{
    memset(j, 0, sizeof *j);
    j->seq = pg_col_i64(r, row, 0);
    pg_col_copy(j->id, sizeof j->id, r, row, 1);
    pg_col_copy(j->mesh_id, sizeof j->mesh_id, r, row, 2);
    pg_col_copy(j->status, sizeof j->status, r, row, 3);
    j->params = pg_col_dup(r, row, 4);
    j->limits = pg_col_dup(r, row, 5);
    j->clamped = pg_col_dup(r, row, 6);
    j->result = pg_col_dup(r, row, 7);
    j->error_code = pg_col_dup(r, row, 8);
    j->error_message = pg_col_dup(r, row, 9);
    j->created = pg_col_i64(r, row, 10);
    j->started = pg_col_i64(r, row, 11);
    j->finished = pg_col_i64(r, row, 12);
    j->cancel_requested = (int)pg_col_i64(r, row, 13);
    j->has_progress = pg_col(r, row, 14) != NULL;
    j->iteration = pg_col_i64(r, row, 14);
    j->cost = pg_col_f64(r, row, 15);
    j->seconds = pg_col_f64(r, row, 16);
    j->bvh_file = !strcmp(PQgetvalue(r, row, 17), "t");
    j->image_file = !strcmp(PQgetvalue(r, row, 18), "t");
    j->heatmap_file = !strcmp(PQgetvalue(r, row, 19), "t");
    j->attempts = (int)pg_col_i64(r, row, 20);
    j->max_attempts = (int)pg_col_i64(r, row, 21);
    pg_col_copy(j->batch_id, sizeof j->batch_id, r, row, 22);
    j->heatmap0_file = !strcmp(PQgetvalue(r, row, 23), "t");
}

/* ---- start-up and failures ---- */

static int p_open(srv_t *s, char *err, size_t errlen) { return pg_init(s, err, errlen); }

static int p_recover(srv_t *s)
{
    /* this daemon's temp files of its last run (its data directory is its own) */
    DIR *d = opendir(s->tmp_dir);
    if (d) {
        struct dirent *de;
        char path[SRV_PATH_MAX];
        while ((de = readdir(d)))
            if (de->d_name[0] != '.' &&
                snprintf(path, sizeof path, "%s/%s", s->tmp_dir, de->d_name) < (int)sizeof path)
                unlink(path);
        closedir(d);
    }
    /* leases of dead daemons expire in the database's clock (also lease.c) */
    int rq = 0, in = 0;
    return pgq_expire(s, &rq, &in) ? -1 : rq + in;
}

static void p_close(srv_t *s)
{
    (void)s;
    pg_shutdown();
}

static int p_ping(srv_t *s) { return pg_get(s) ? 0 : -1; }

static int p_take_failure(srv_t *s, char *msg, size_t len)
{
    (void)s;
    return pg_take_failure(msg, len);
}

static int db_fail(store_err *e)
{
    char why[200];
    switch (pg_take_failure(why, sizeof why)) {
    case SF_FULL:
        return store_seterr(e, 507, "insufficient_storage", NULL,
                            "the database is out of disk space: nothing was stored");
    case SF_BUSY:
        return store_seterr(e, 503, "database_busy", NULL, "the database is busy; retry");
    case SF_UNAVAILABLE:
        return store_seterr(e, 503, "database_unavailable", NULL,
                            "the database cannot be reached; retry");
    case SF_IO:
        return store_seterr(e, 500, "storage", NULL, "the database cannot be written: %s", why);
    default:
        return store_seterr(e, 500, "database", NULL, "database error");
    }
}

int pg_store_fail(store_err *e) { return db_fail(e); }

/* ---- meshes ---- */

/* Inside the caller's transaction: dedup by content (an advisory lock on
 * the hash makes equal uploads to different daemons wait for each other),
 * else the bytes as a blob and the row. 0 or -1 with e. */
static int mesh_commit(pg_conn *c, upload_t *u, mesh_info *mi, int *existed, store_err *e)
{
    *existed = 0;
    const char *sha[1] = {mi->sha256};
    PGresult *r = pg_exec(c, SQL_MESH_LOCK, 1, sha, NULL, NULL, 0);
    if (!r)
        return db_fail(e);
    PQclear(r);
    r = pg_exec(c, SQL_MESH_BY_SHA, 1, sha, NULL, NULL, 0);
    if (!r)
        return db_fail(e);
    if (PQntuples(r) > 0) {
        row_to_mesh(r, 0, mi);
        PQclear(r);
        *existed = 1;
        upload_discard(u);
        return 0;
    }
    PQclear(r);
    if (util_new_id('m', mi->id))
        return store_seterr(e, 500, "internal", NULL, "cannot make a mesh id");
    long long blob = pg_blob_from_fd(c, u->fd);
    if (blob < 0)
        return db_fail(e);
    char b[6][32], bl[24], lo[3][32], hi[3][32];
    snprintf(b[0], 32, "%llu", (unsigned long long)mi->bytes);
    snprintf(b[1], 32, "%u", mi->triangles);
    snprintf(b[2], 32, "%u", mi->vertices);
    snprintf(b[3], 32, "%u", mi->degenerate);
    for (int k = 0; k < 3; k++) {
        snprintf(lo[k], 32, "%.17g", mi->lo[k]);
        snprintf(hi[k], 32, "%.17g", mi->hi[k]);
    }
    const char *v[15] = {mi->id,  mi->sha256, mi->format, mi->name[0] ? mi->name : NULL,
                         b[0],    b[1],       b[2],       b[3],
                         lo[0],   lo[1],      lo[2],      hi[0],
                         hi[1],   hi[2],      pg_i64(bl, blob)};
    r = pg_exec(c, SQL_MESH_INSERT, 15, v, NULL, NULL, 0);
    if (!r)
        return db_fail(e);
    mi->created = strtoll(PQgetvalue(r, 0, 0), NULL, 10);
    PQclear(r);
    faultpt("mesh_renamed"); /* the bytes and the row are written, not committed */
    return 0;
}

static int p_mesh_put(srv_t *s, upload_t *u, mesh_info *mi, int *existed, store_err *e)
{
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return db_fail(e);
    if (mesh_commit(c, u, mi, existed, e)) {
        pg_rollback(c);
        return -1;
    }
    if (pg_commit(c)) {
        pg_rollback(c);
        return db_fail(e);
    }
    upload_discard(u); /* the bytes are in the database now */
    faultpt("mesh_committed");
    return 0;
}

static int p_mesh_get(srv_t *s, const char *id, mesh_info *mi)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    PGresult *r = pg_exec(c, SQL_MESH_BY_ID, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int found = PQntuples(r) > 0;
    if (found)
        row_to_mesh(r, 0, mi);
    PQclear(r);
    return found;
}

static int64_t seq_of(srv_t *s, const char *sql, const char *id)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    long long seq;
    return pg_one_i64(c, sql, 1, v, &seq) < 0 ? -1 : seq;
}

static int64_t p_mesh_seq(srv_t *s, const char *id) { return seq_of(s, SQL_MESH_SEQ, id); }

static int p_mesh_list(srv_t *s, int64_t after, int limit, mesh_each_fn fn, void *ctx,
                       int *more)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char a[24], l[24];
    const char *v[2] = {pg_i64(a, after), pg_i64(l, limit + 1)};
    PGresult *r = pg_exec(c, SQL_MESH_LIST, 2, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int n = PQntuples(r);
    *more = n > limit;
    for (int i = 0; i < n && i < limit; i++) {
        mesh_info mi;
        row_to_mesh(r, i, &mi);
        fn(ctx, &mi);
    }
    PQclear(r);
    return 0;
}

static int p_mesh_delete(srv_t *s, const char *id, mesh_info *mi)
{
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return -1;
    const char *v[1] = {id};
    PGresult *r = pg_exec(c, SQL_MESH_FOR_DELETE, 1, v, NULL, NULL, 0);
    if (!r)
        goto fail;
    if (PQntuples(r) == 0) {
        PQclear(r);
        pg_rollback(c);
        return 0;
    }
    row_to_mesh(r, 0, mi);
    char blob[24];
    pg_col_copy(blob, sizeof blob, r, 0, 15);
    PQclear(r);
    r = pg_exec(c, SQL_IN_USE, 1, v, NULL, NULL, 0);
    if (!r)
        goto fail;
    int used = PQntuples(r) > 0;
    PQclear(r);
    if (used) {
        pg_rollback(c);
        return 2;
    }
    const char *bv[1] = {blob};
    if (pg_cmd(c, SQL_MESH_DELETE, 1, v) < 0 || pg_cmd(c, SQL_BLOB_DELETE, 1, bv) < 0 ||
        pg_commit(c))
        goto fail;
    return 1;
fail:
    pg_rollback(c);
    return -1;
}

static int p_mesh_fetch(srv_t *s, const mesh_info *mi, char *path, size_t len, int *temp,
                        char *err, size_t errlen)
{
    *temp = 0;
    pg_conn *c = pg_get(s);
    if (!c) {
        snprintf(err, errlen, "the database cannot be reached");
        return -1;
    }
    const char *v[1] = {mi->id};
    PGresult *r = pg_exec(c, SQL_MESH_BLOB, 1, v, NULL, NULL, 0);
    if (!r || PQntuples(r) == 0) {
        PQclear(r);
        snprintf(err, errlen, "mesh %s is not stored", mi->id);
        return -1;
    }
    long long blob = pg_col_i64(r, 0, 0);
    PQclear(r);
    if (snprintf(path, len, "%s/mesh-XXXXXX", s->tmp_dir) >= (int)len) {
        snprintf(err, errlen, "temp path too long");
        return -1;
    }
    int fd = mkstemp(path);
    FILE *f = fd >= 0 ? fdopen(fd, "wb") : NULL;
    if (!f) {
        if (fd >= 0) {
            close(fd);
            unlink(path);
        }
        snprintf(err, errlen, "cannot create a temp file for the mesh");
        return -1;
    }
    int rc = pg_blob_to_file(s, blob, f, err, errlen);
    if (fclose(f) && !rc) {
        snprintf(err, errlen, "writing the mesh's temp file failed");
        rc = -1;
    }
    if (rc) {
        unlink(path);
        return -1;
    }
    *temp = 1;
    return 0;
}

/* ---- jobs ---- */

int pg_queued_locked(pg_conn *c, long long *queued)
{
    /* two statements: the count's snapshot is taken after the lock is held */
    PGresult *r = pg_exec(c, SQL_QUEUE_LOCK, 0, NULL, NULL, NULL, 0);
    if (!r)
        return -1;
    PQclear(r);
    return pg_one_i64(c, SQL_QUEUED, 0, NULL, queued) == 1 ? 0 : -1;
}

static int p_job_submit(srv_t *s, upload_t *u, mesh_info *mi, const job_new *n,
                        char id[ID_BUF], int *existed, store_err *e)
{
    *existed = 1;
    if (n->replayed)
        *n->replayed = 0;
    pg_conn *c = pg_get(s);
    if (!c || pg_begin(c))
        return db_fail(e);
    char *params = NULL;
    int rc = -1;
    if (n->idem_key) {
        int k = pg_idem_check(c, "job", n->idem_key, n->fingerprint, id);
        if (k < 0) {
            db_fail(e);
            goto out;
        }
        if (k == 2) {
            store_seterr(e, 422, "idempotency_key_reused", "Idempotency-Key",
                         "this Idempotency-Key was used for another request (job %s)", id);
            goto out;
        }
        if (k == 1) {
            pg_rollback(c);
            *n->replayed = 1;
            if (u)
                upload_discard(u);
            return 0;
        }
    }
    if (u) {
        if (mesh_commit(c, u, mi, existed, e))
            goto out;
    } else { /* FOR SHARE: a concurrent DELETE of the mesh waits for this commit */
        const char *v[1] = {n->mesh_id};
        PGresult *r = pg_exec(c, SQL_MESH_SHARE, 1, v, NULL, NULL, 0);
        if (!r) {
            db_fail(e);
            goto out;
        }
        int found = PQntuples(r) > 0;
        if (found)
            row_to_mesh(r, 0, mi);
        PQclear(r);
        if (!found) {
            store_seterr(e, 404, "mesh_not_found", "mesh_id", "no mesh with id '%s'",
                         n->mesh_id);
            goto out;
        }
    }
    long long queued;
    if (pg_queued_locked(c, &queued)) {
        db_fail(e);
        goto out;
    }
    if (queued >= (long long)n->max_queue) {
        store_seterr(e, 429, "queue_full", NULL,
                     "the job queue is full (--max-queue); retry later");
        goto out;
    }
    if (u && !cJSON_AddStringToObject(n->effective, "mesh_id", mi->id)) {
        store_seterr(e, 500, "internal", NULL, "out of memory");
        goto out;
    }
    params = cJSON_PrintUnformatted(n->effective);
    char ma[24];
    if (!params || util_new_id('j', id)) {
        store_seterr(e, 500, "internal", NULL, "out of memory");
        goto out;
    }
    const char *v[6] = {id, mi->id, params, n->limits, n->clamped, pg_i64(ma, n->max_attempts)};
    if (pg_cmd(c, SQL_JOB_INSERT, 6, v) != 1 ||
        (n->idem_key && pg_idem_put(c, "job", n->idem_key, n->fingerprint, id)) || pg_commit(c)) {
        db_fail(e);
        goto out;
    }
    rc = 0;
out:
    free(params);
    if (rc)
        pg_rollback(c);
    if (!rc && u)
        upload_discard(u);
    return rc;
}

static int p_job_get(srv_t *s, const char *id, job_row *j)
{
    memset(j, 0, sizeof *j);
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *v[1] = {id};
    PGresult *r = pg_exec(c, SQL_JOB_GET, 1, v, NULL, NULL, 0);
    if (!r)
        return -1;
    int found = PQntuples(r) > 0;
    if (found)
        pg_row_to_job(r, 0, j);
    PQclear(r);
    return found;
}

static int64_t p_job_seq(srv_t *s, const char *id) { return seq_of(s, SQL_JOB_SEQ, id); }

static int p_job_list(srv_t *s, const char *status, const char *mesh_id, int64_t after,
                      int limit, job_each_fn fn, void *ctx, int *more)
{
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    const char *sql = status && mesh_id ? SQL_LIST_BOTH
                      : status          ? SQL_LIST_STATUS
                      : mesh_id         ? SQL_LIST_MESH
                                        : SQL_LIST_ALL;
    char a[24], l[24];
    const char *v[4];
    int n = 0;
    if (status)
        v[n++] = status;
    if (mesh_id)
        v[n++] = mesh_id;
    v[n++] = pg_i64(a, after);
    v[n++] = pg_i64(l, limit + 1);
    PGresult *r = pg_exec(c, sql, n, v, NULL, NULL, 0);
    if (!r)
        return -1;
    n = PQntuples(r);
    *more = n > limit;
    for (int i = 0; i < n && i < limit; i++) {
        job_row j;
        pg_row_to_job(r, i, &j);
        fn(ctx, &j);
        job_row_free(&j);
    }
    PQclear(r);
    return 0;
}

static int p_job_counts(srv_t *s, int64_t counts[JOB_STATE_COUNT])
{
    memset(counts, 0, JOB_STATE_COUNT * sizeof *counts);
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    PGresult *r = pg_exec(c, SQL_COUNTS, 0, NULL, NULL, NULL, 0);
    if (!r)
        return -1;
    for (int i = 0; i < PQntuples(r); i++)
        for (int k = 0; k < JOB_STATE_COUNT; k++)
            if (!strcmp(PQgetvalue(r, i, 0), job_state_name(k)))
                counts[k] = pg_col_i64(r, i, 1);
    PQclear(r);
    return 0;
}

static int p_blob_open(srv_t *s, const char *id, int kind, store_blob **out)
{
    *out = NULL;
    pg_conn *c = pg_get(s);
    if (!c)
        return -1;
    char k[24];
    const char *v[2] = {id, pg_i64(k, kind)};
    PGresult *r = pg_exec(c, SQL_RESULT_BLOB, 2, v, NULL, NULL, 0);
    if (!r)
        return -1;
    if (PQntuples(r) == 0) {
        PQclear(r);
        return 0;
    }
    long long blob = pg_col_i64(r, 0, 0);
    uint64_t size = (uint64_t)pg_col_i64(r, 0, 1);
    PQclear(r);
    *out = pg_blob_reader(s, blob, size);
    return *out ? 1 : -1;
}

const store_ops store_pg_ops = {
    .name = "postgresql",
    .poll_s = 0.25,
    .open = p_open,
    .recover = p_recover,
    .close = p_close,
    .ping = p_ping,
    .take_failure = p_take_failure,
    .mesh_put = p_mesh_put,
    .mesh_get = p_mesh_get,
    .mesh_seq = p_mesh_seq,
    .mesh_list = p_mesh_list,
    .mesh_delete = p_mesh_delete,
    .mesh_fetch = p_mesh_fetch,
    .job_submit = p_job_submit,
    .job_get = p_job_get,
    .job_seq = p_job_seq,
    .job_list = p_job_list,
    .job_counts = p_job_counts,
    .job_cancel = pgq_cancel,
    .history = pgq_history,
    .blob_open = p_blob_open,
    .batch_submit = pgb_submit,
    .batch_get = pgb_get,
    .batch_seq = pgb_seq,
    .batch_list = pgb_list,
    .batch_members = pgb_members,
    .batch_cancel = pgb_cancel,
    .queued_groups = pgb_queued_groups,
    .claim = pgq_claim,
    .unclaim = pgq_unclaim,
    .renew = pgq_renew,
    .expire = pgq_expire,
    .write_history = pgq_write_history,
    .finish = pgq_finish,
};
