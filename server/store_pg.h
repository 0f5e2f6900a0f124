/* store_pg.h - the parts of the PostgreSQL back end (store_pg.c ties them
 * into store_ops): blobs in chunks (store_pg_blob.c), the queue
 * (store_pg_queue.c). Functions taking a pg_conn run inside the caller's
 * transaction when there is one. */
#ifndef BVHOPTD_STORE_PG_H
#define BVHOPTD_STORE_PG_H

#include <stdint.h>
#include <stdio.h>

#include "pg.h"
#include "srv.h"
#include "store.h"

/* ---- store_pg_blob.c ---- */

/* Bytes per blob_chunks row. */
#define PG_CHUNK (256 * 1024)

/* A blob being written: chunk rows go out as the buffer fills. */
typedef struct pg_blob_writer {
    pg_conn *c;
    long long id;
    uint64_t bytes;
    int n;       /* next chunk number */
    int failed;  /* sticky */
    size_t used;
    unsigned char *buf; /* PG_CHUNK bytes */
} pg_blob_writer;

/* Creates the blob row. 0 or -1. */
int pg_blob_begin(pg_blob_writer *w, pg_conn *c);
/* bvh_write_fn: appends (ctx is the writer). 0 or -1. */
int pg_blob_write(void *ctx, const void *data, size_t len);
/* Writes the last chunk and the size; frees the buffer. 0 or -1. */
int pg_blob_end(pg_blob_writer *w);
/* Frees the buffer after a failure (the caller rolls back). */
void pg_blob_abort(pg_blob_writer *w);
/* A FILE* appending to w (for png_out_write); NULL on failure. */
FILE *pg_blob_file(pg_blob_writer *w);

/* The whole of file descriptor fd (from offset 0) as a new blob. id or -1. */
long long pg_blob_from_fd(pg_conn *c, int fd);
/* Copies blob id into file f. 0 or -1 with err. */
int pg_blob_to_file(srv_t *s, long long id, FILE *f, char *err, size_t errlen);
/* Opens blob id of the given size for streaming (store_blob). NULL on OOM. */
store_blob *pg_blob_reader(srv_t *s, long long id, uint64_t size);

/* ---- store_pg_queue.c ---- */

int pgq_claim(srv_t *s, claimed_job *j);
int pgq_unclaim(srv_t *s, const claimed_job *j);
int pgq_renew(srv_t *s, const claimed_job *j, int *cancel);
int pgq_expire(srv_t *s, int *requeued, int *interrupted);
int pgq_write_history(srv_t *s, const claimed_job *j, const opt_progress *rows, size_t n);
int pgq_finish(srv_t *s, const claimed_job *j, const job_final *f, const job_outputs *o,
               char *err, size_t errlen);
int pgq_cancel(srv_t *s, const char *id);
int pgq_history(srv_t *s, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
                void *ctx, uint64_t *got);

/* ---- store_pg_batch.c: batches, members, idempotency keys ---- */

/* The columns of a job row, in the order pg_row_to_job reads them. */
#define PG_JOB_COLS                                                                        \
    "jobs.seq, jobs.id, jobs.mesh_id, jobs.status, jobs.params, jobs.limits, "            \
    "jobs.clamped, jobs.result, jobs.error_code, jobs.error_message, jobs.created, "      \
    "jobs.started, jobs.finished, jobs.cancel_requested, jobs.iteration, jobs.cost, "     \
    "jobs.seconds, jobs.bvh_blob IS NOT NULL, jobs.image_blob IS NOT NULL, "              \
    "jobs.heatmap_blob IS NOT NULL, jobs.attempts, jobs.max_attempts, "                   \
    "(SELECT b.id FROM batches b WHERE b.seq = jobs.batch_seq), "                         \
    "jobs.heatmap0_blob IS NOT NULL"
#define PG_JOB_NCOLS 24 /* columns in PG_JOB_COLS */
void pg_row_to_job(const PGresult *r, int row, job_row *j); /* store_pg.c */

/* Inside the caller's transaction, under an advisory lock on the key (so
 * concurrent retries wait for the first): as sq_idem_check (sqlite_store.h). */
int pg_idem_check(pg_conn *c, const char *kind, const char *key, const char *fp,
                  char target[ID_BUF]);
int pg_idem_put(pg_conn *c, const char *kind, const char *key, const char *fp,
                const char *target);
int pgb_submit(srv_t *s, const batch_new *n, char id[ID_BUF], int *replayed, store_err *e);
int pgb_get(srv_t *s, const char *id, batch_row *b);
int64_t pgb_seq(srv_t *s, const char *id);
int pgb_list(srv_t *s, int64_t after_seq, int limit, batch_each_fn fn, void *ctx, int *more);
int pgb_members(srv_t *s, int64_t seq, member_fn fn, void *ctx);
int pgb_cancel(srv_t *s, int64_t seq, int64_t *cancelled, int64_t *flagged);
int pgb_queued_groups(srv_t *s, int limit, queued_fn fn, void *ctx);
/* Fills e from this thread's last failure (as store_pg.c's answers); -1. */
int pg_store_fail(store_err *e);

/* Inside the caller's transaction: the number of queued jobs (every
 * daemon's), under a transaction lock that every submit takes before it
 * counts, so submits through different daemons cannot both pass
 * --max-queue on the same count. 0 or -1 (failure recorded). */
int pg_queued_locked(pg_conn *c, long long *queued);

#endif
