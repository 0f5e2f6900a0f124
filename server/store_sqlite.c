/* store_sqlite.c - the embedded back end of store.h: SQLite (db.h) for
 * rows, files under --data for the mesh bytes and the result blobs
 * (sqlite_meshes.c, sqlite_results.c), the queue in sqlite_queue.c. One
 * daemon owns a data directory (main.c locks it). */
#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "faultpt.h"
#include "meshstore.h"
#include "sqlite_store.h"

/* The thread's connection; NULL is reported by take_failure as SF_IO. */
static db_conn *conn(srv_t *s) { return db_get(s); }

static int sq_open(srv_t *s, char *err, size_t errlen) { return db_init(s, err, errlen); }

static int sq_recover(srv_t *s)
{
    db_conn *c = conn(s);
    int rq = 0, in = 0;
    if (!c)
        return -1;
    int rc = sq_queue_expire(s, c, &rq, &in);
    sq_mesh_gc(s, c);
    sq_results_gc(s, c);
    return rc ? -1 : rq + in;
}

static void sq_close(srv_t *s)
{
    (void)s;
    db_shutdown();
}

static int sq_ping(srv_t *s) { return conn(s) ? 0 : -1; }

static int sq_take_failure(srv_t *s, char *msg, size_t len)
{
    db_conn *c = conn(s);
    int rc = c ? db_take_failure(c) : SQLITE_CANTOPEN;
    snprintf(msg, len, "%s", sqlite3_errstr(rc));
    switch (rc & 0xff) {
    case SQLITE_OK:
        return SF_NONE;
    case SQLITE_FULL:
        return SF_FULL;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
        return SF_BUSY;
    case SQLITE_READONLY:
    case SQLITE_IOERR:
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
        return SF_IO;
    default:
        return SF_OTHER;
    }
}

/* ---- meshes ---- */

static int db_fail(srv_t *s, store_err *e)
{
    char why[128];
    switch (sq_take_failure(s, why, sizeof why)) {
    case SF_FULL:
        return store_seterr(e, 507, "insufficient_storage", NULL,
                            "the disk holding the data directory is full: nothing was stored");
    case SF_BUSY:
        return store_seterr(e, 503, "database_busy", NULL, "the database is busy; retry");
    case SF_IO:
        return store_seterr(e, 500, "storage", NULL, "the database cannot be written: %s", why);
    default:
        return store_seterr(e, 500, "database", NULL, "database error");
    }
}

static int sq_mesh_put(srv_t *s, upload_t *u, mesh_info *mi, int *existed, store_err *e)
{
    db_conn *c = conn(s);
    if (!c || db_begin(c))
        return db_fail(s, e);
    if (sq_mesh_commit(s, c, u, mi, existed, e)) {
        db_rollback(c);
        return -1;
    }
    if (db_commit(c)) {
        db_rollback(c);
        if (!*existed)
            sq_mesh_unlink(s, mi);
        return db_fail(s, e);
    }
    faultpt("mesh_committed");
    return 0;
}

static int sq_mesh_get_op(srv_t *s, const char *id, mesh_info *mi)
{
    db_conn *c = conn(s);
    return c ? sq_mesh_get(c, id, mi) : -1;
}

static int64_t sq_mesh_seq_op(srv_t *s, const char *id)
{
    db_conn *c = conn(s);
    return c ? sq_mesh_seq(c, id) : -1;
}

static int sq_mesh_list_op(srv_t *s, int64_t after, int limit, mesh_each_fn fn, void *ctx,
                           int *more)
{
    db_conn *c = conn(s);
    return c ? sq_mesh_list(c, after, limit, fn, ctx, more) : -1;
}

static int sq_mesh_delete(srv_t *s, const char *id, mesh_info *mi)
{
    db_conn *c = conn(s);
    if (!c || db_begin(c))
        return -1;
    int rc = sq_mesh_get(c, id, mi);
    if (rc != 1) {
        db_rollback(c);
        return rc;
    }
    int used = sq_job_mesh_in_use(c, mi->id);
    if (used) {
        db_rollback(c);
        return used < 0 ? -1 : 2;
    }
    if (sq_mesh_delete_row(c, mi->id) || db_commit(c)) {
        db_rollback(c);
        return -1;
    }
    sq_mesh_unlink(s, mi);
    return 1;
}

static int sq_mesh_fetch(srv_t *s, const mesh_info *mi, char *path, size_t len, int *temp,
                         char *err, size_t errlen)
{
    *temp = 0;
    if (sq_mesh_path(s, mi->id, mi->format, path, len)) {
        snprintf(err, errlen, "mesh path too long");
        return -1;
    }
    return 0;
}

/* ---- jobs ---- */

static int sq_job_submit(srv_t *s, upload_t *u, mesh_info *mi, const job_new *n,
                         char id[ID_BUF], int *existed, store_err *e)
{
    *existed = 1;
    if (n->replayed)
        *n->replayed = 0;
    db_conn *c = conn(s);
    if (!c || db_begin(c))
        return db_fail(s, e);
    if (n->idem_key) {
        int k = sq_idem_check(c, "job", n->idem_key, n->fingerprint, id);
        if (k == 1 || k == 2) {
            db_rollback(c);
            if (k == 2)
                return store_seterr(e, 422, "idempotency_key_reused", "Idempotency-Key",
                                    "this Idempotency-Key was used for another request "
                                    "(job %s)", id);
            *n->replayed = 1;
            return 0;
        }
        if (k < 0) {
            db_rollback(c);
            return db_fail(s, e);
        }
    }
    if (u) {
        if (sq_mesh_commit(s, c, u, mi, existed, e)) {
            db_rollback(c);
            return -1;
        }
    } else {
        int rc = sq_mesh_get(c, n->mesh_id, mi);
        if (rc != 1) {
            db_rollback(c);
            if (rc < 0)
                return db_fail(s, e);
            return store_seterr(e, 404, "mesh_not_found", "mesh_id", "no mesh with id '%s'",
                                n->mesh_id);
        }
    }
    int64_t queued = sq_job_count_status(c, "queued");
    char *params = NULL;
    int rc = -1;
    if (queued >= 0 && queued >= (int64_t)n->max_queue) {
        store_seterr(e, 429, "queue_full", NULL,
                     "the job queue is full (--max-queue); retry later");
        goto out;
    }
    if (u && !cJSON_AddStringToObject(n->effective, "mesh_id", mi->id))
        goto dbfail;
    params = cJSON_PrintUnformatted(n->effective);
    if (queued < 0 || !params || util_new_id('j', id) ||
        sq_job_insert(c, id, mi->id, params, n->limits, n->clamped, n->max_attempts,
                      util_now_ms(), 0) ||
        (n->idem_key && sq_idem_put(c, "job", n->idem_key, n->fingerprint, id)) ||
        db_commit(c))
        goto dbfail;
    rc = 0;
    goto out;
dbfail:
    db_rollback(c);
    db_fail(s, e);
out:
    free(params);
    if (rc) {
        db_rollback(c);
        if (!*existed)
            sq_mesh_unlink(s, mi);
    }
    return rc;
}

static int sq_job_get_op(srv_t *s, const char *id, job_row *j)
{
    db_conn *c = conn(s);
    if (!c) {
        memset(j, 0, sizeof *j);
        return -1;
    }
    return sq_job_get(c, id, j);
}

static int64_t sq_job_seq_op(srv_t *s, const char *id)
{
    db_conn *c = conn(s);
    return c ? sq_job_seq(c, id) : -1;
}

static int sq_job_list_op(srv_t *s, const char *status, const char *mesh_id, int64_t after,
                          int limit, job_each_fn fn, void *ctx, int *more)
{
    db_conn *c = conn(s);
    return c ? sq_job_list(c, status, mesh_id, after, limit, fn, ctx, more) : -1;
}

static int sq_job_counts_op(srv_t *s, int64_t counts[JOB_STATE_COUNT])
{
    db_conn *c = conn(s);
    return c ? sq_job_counts(c, counts) : -1;
}

static int sq_job_cancel(srv_t *s, const char *id)
{
    db_conn *c = conn(s);
    return c ? sq_queue_cancel(c, id) : -1;
}

static int sq_history_op(srv_t *s, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
                         void *ctx, uint64_t *got)
{
    db_conn *c = conn(s);
    return c ? sq_history(c, seq, from, limit, fn, ctx, got) : -1;
}

/* ---- batches ---- */

static int sq_batch_submit_op(srv_t *s, const batch_new *n, char id[ID_BUF], int *replayed,
                              store_err *e)
{
    db_conn *c = conn(s);
    if (!c)
        return db_fail(s, e);
    if (sq_batch_submit(c, n, id, replayed, e) == 0)
        return 0;
    return e->status ? -1 : db_fail(s, e);
}

static int sq_batch_get_op(srv_t *s, const char *id, batch_row *b)
{
    db_conn *c = conn(s);
    if (!c) {
        memset(b, 0, sizeof *b);
        return -1;
    }
    return sq_batch_get(c, id, b);
}

static int64_t sq_batch_seq_op(srv_t *s, const char *id)
{
    db_conn *c = conn(s);
    return c ? sq_batch_seq(c, id) : -1;
}

static int sq_batch_list_op(srv_t *s, int64_t after, int limit, batch_each_fn fn, void *ctx,
                            int *more)
{
    db_conn *c = conn(s);
    return c ? sq_batch_list(c, after, limit, fn, ctx, more) : -1;
}

static int sq_batch_members_op(srv_t *s, int64_t seq, member_fn fn, void *ctx)
{
    db_conn *c = conn(s);
    return c ? sq_batch_members(c, seq, fn, ctx) : -1;
}

static int sq_batch_cancel_op(srv_t *s, int64_t seq, int64_t *cancelled, int64_t *flagged)
{
    db_conn *c = conn(s);
    return c ? sq_batch_cancel(c, seq, cancelled, flagged) : -1;
}

static int sq_queued_groups_op(srv_t *s, int limit, queued_fn fn, void *ctx)
{
    db_conn *c = conn(s);
    return c ? sq_queued_groups(c, limit, fn, ctx) : -1;
}

/* ---- result blobs: files ---- */

typedef struct file_blob {
    store_blob b;
    int fd;
} file_blob;

static ssize_t file_read(store_blob *b, void *buf, size_t len)
{
    file_blob *f = (file_blob *)b;
    ssize_t n;
    do
        n = read(f->fd, buf, len);
    while (n < 0 && errno == EINTR);
    return n;
}

static void file_close(store_blob *b)
{
    file_blob *f = (file_blob *)b;
    close(f->fd);
    free(f);
}

static int sq_blob_open(srv_t *s, const char *id, int kind, store_blob **out)
{
    *out = NULL;
    job_row j;
    int rc = sq_job_get_op(s, id, &j);
    if (rc != 1)
        return rc;
    int have = kind == RES_BVH    ? j.bvh_file
               : kind == RES_PNG  ? j.image_file
               : kind == RES_HEAT ? j.heatmap_file
                                  : j.heatmap0_file;
    job_row_free(&j);
    char path[SRV_PATH_MAX];
    if (!have || sq_results_path(s, id, kind, path, sizeof path))
        return 0;
    int fd = open(path, O_RDONLY | O_CLOEXEC);
    struct stat sb;
    if (fd < 0 || fstat(fd, &sb) || sb.st_size < 0) {
        if (fd >= 0)
            close(fd);
        return 0;
    }
    file_blob *f = calloc(1, sizeof *f);
    if (!f) {
        close(fd);
        return -1;
    }
    f->b.size = (uint64_t)sb.st_size;
    f->b.read = file_read;
    f->b.close = file_close;
    f->fd = fd;
    *out = &f->b;
    return 1;
}

/* ---- the queue ---- */

static int sq_claim(srv_t *s, claimed_job *j)
{
    db_conn *c = conn(s);
    if (!c) {
        memset(j, 0, sizeof *j);
        return -1;
    }
    return sq_queue_claim(s, c, j);
}

static int sq_unclaim(srv_t *s, const claimed_job *j)
{
    db_conn *c = conn(s);
    return c ? sq_queue_unclaim(c, j) : -1;
}

static int sq_renew(srv_t *s, const claimed_job *j, int *cancel)
{
    db_conn *c = conn(s);
    return c ? sq_queue_renew(s, c, j, cancel) : -1;
}

static int sq_expire(srv_t *s, int *requeued, int *interrupted)
{
    db_conn *c = conn(s);
    return c ? sq_queue_expire(s, c, requeued, interrupted) : -1;
}

static int sq_write_history(srv_t *s, const claimed_job *j, const opt_progress *rows, size_t n)
{
    db_conn *c = conn(s);
    return c ? sq_queue_write_history(c, j, rows, n) : -1;
}

/* Result files first (each fsynced and renamed), results/ fsynced, then the
 * row that claims them; any failure removes the files again. */
static int sq_finish(srv_t *s, const claimed_job *j, const job_final *f, const job_outputs *o,
                     char *err, size_t errlen)
{
    db_conn *c = conn(s);
    if (!c)
        return -1;
    int bvh = 0, image = 0, heat = 0, heat0 = 0;
    if (o && o->tree) {
        int ok = sq_results_write_bvh(s, j->id, o->tree, o->offset, err, errlen) == 0;
        bvh = ok;
        if (ok && o->image)
            ok = image = sq_results_write_png(s, j->id, RES_PNG, o->image, err, errlen) == 0;
        if (ok && o->heatmap)
            ok = heat = sq_results_write_png(s, j->id, RES_HEAT, o->heatmap, err, errlen) == 0;
        if (ok && o->heatmap_before)
            ok = heat0 = sq_results_write_png(s, j->id, RES_HEAT0, o->heatmap_before, err,
                                              errlen) == 0;
        if (ok && sq_results_sync(s))
            ok = 0, snprintf(err, errlen, "fsync of the results directory failed");
        if (!ok) {
            sq_results_unlink(s, j->id);
            return -2;
        }
    }
    int rc = sq_queue_finish(c, j, f, bvh, image, heat, heat0);
    if (rc && (bvh || image || heat || heat0))
        sq_results_unlink(s, j->id);
    return rc;
}

const store_ops store_sqlite_ops = {
    .name = "sqlite",
    .poll_s = 2.0,
    .open = sq_open,
    .recover = sq_recover,
    .close = sq_close,
    .ping = sq_ping,
    .take_failure = sq_take_failure,
    .mesh_put = sq_mesh_put,
    .mesh_get = sq_mesh_get_op,
    .mesh_seq = sq_mesh_seq_op,
    .mesh_list = sq_mesh_list_op,
    .mesh_delete = sq_mesh_delete,
    .mesh_fetch = sq_mesh_fetch,
    .job_submit = sq_job_submit,
    .job_get = sq_job_get_op,
    .job_seq = sq_job_seq_op,
    .job_list = sq_job_list_op,
    .job_counts = sq_job_counts_op,
    .job_cancel = sq_job_cancel,
    .history = sq_history_op,
    .blob_open = sq_blob_open,
    .batch_submit = sq_batch_submit_op,
    .batch_get = sq_batch_get_op,
    .batch_seq = sq_batch_seq_op,
    .batch_list = sq_batch_list_op,
    .batch_members = sq_batch_members_op,
    .batch_cancel = sq_batch_cancel_op,
    .queued_groups = sq_queued_groups_op,
    .claim = sq_claim,
    .unclaim = sq_unclaim,
    .renew = sq_renew,
    .expire = sq_expire,
    .write_history = sq_write_history,
    .finish = sq_finish,
};
