/* sqlite_store.h - the parts of the SQLite back end (store_sqlite.c ties
 * them into store_ops): rows through db.h, bytes in files under --data.
 * Functions taking a db_conn run inside the caller's transaction when there
 * is one. */
#ifndef BVHOPTD_SQLITE_STORE_H
#define BVHOPTD_SQLITE_STORE_H

#include <stdint.h>

#include "db.h"
#include "srv.h"
#include "store.h"
#include "upload.h"

/* ---- sqlite_meshes.c: rows of the meshes table, files meshes/<id>.<format> ---- */

/* If a mesh with the same content exists, fills mi from it and sets *existed
 * (the upload is discarded); otherwise gives mi a new id, fsyncs and renames
 * the upload into place and inserts the row (*existed = 0; the caller
 * unlinks the file with sq_mesh_unlink if it then rolls back). 0 or -1 with e. */
int sq_mesh_commit(srv_t *s, db_conn *c, upload_t *u, mesh_info *mi, int *existed,
                   store_err *e);
int sq_mesh_get(db_conn *c, const char *id, mesh_info *mi);
int64_t sq_mesh_seq(db_conn *c, const char *id);
int sq_mesh_list(db_conn *c, int64_t after_seq, int limit, mesh_each_fn fn, void *ctx,
                 int *more);
int sq_mesh_delete_row(db_conn *c, const char *id);
int sq_mesh_path(const srv_t *s, const char *id, const char *format, char *buf, size_t len);
void sq_mesh_unlink(const srv_t *s, const mesh_info *mi);
/* Removes tmp/ leftovers and mesh files that have no row. */
void sq_mesh_gc(srv_t *s, db_conn *c);

/* ---- sqlite_jobs.c: rows of the jobs table ---- */

/* The columns of a job row (sq_job_row reads them in this order). */
#define SQ_JOB_COLS                                                                        \
    "jobs.seq, jobs.id, jobs.mesh_id, jobs.status, jobs.params, jobs.limits, "            \
    "jobs.clamped, jobs.result, jobs.error_code, jobs.error_message, jobs.created, "      \
    "jobs.started, jobs.finished, jobs.cancel_requested, jobs.iteration, jobs.cost, "     \
    "jobs.seconds, jobs.bvh_file, jobs.image_file, jobs.heatmap_file, jobs.attempts, "    \
    "jobs.max_attempts, (SELECT b.id FROM batches b WHERE b.seq = jobs.batch_seq), "       \
    "jobs.heatmap0_file"
#define SQ_JOB_NCOLS 24 /* columns in SQ_JOB_COLS */


int sq_job_get(db_conn *c, const char *id, job_row *j);
int64_t sq_job_seq(db_conn *c, const char *id);
int sq_job_list(db_conn *c, const char *status, const char *mesh_id, int64_t after_seq,
                int limit, job_each_fn fn, void *ctx, int *more);
/* batch_seq 0: a single job (the current fair-share ticket); else its batch's. */
int sq_job_insert(db_conn *c, const char *id, const char *mesh_id, const char *params,
                  const char *limits, const char *clamped, int max_attempts, int64_t created,
                  int64_t batch_seq);
/* Hands out the next fair-share ticket (queue_turns.n + 1). 0 or -1. */
int sq_queue_ticket(db_conn *c);
/* A job row from a statement whose first columns are JOB_COLS (sqlite_jobs.c). */
void sq_job_row(sqlite3_stmt *st, job_row *j);
int64_t sq_job_count_status(db_conn *c, const char *status);
/* 1 if queued or running jobs use the mesh, 0 if none, -1 on error. */
int sq_job_mesh_in_use(db_conn *c, const char *mesh_id);
int sq_job_counts(db_conn *c, int64_t counts[JOB_STATE_COUNT]);
/* Steps st, whose rows are (status, count), into counts by job state (other
 * names are ignored) and resets it. 0 or -1. */
int sq_state_counts(sqlite3_stmt *st, int64_t counts[JOB_STATE_COUNT]);

/* ---- sqlite_batches.c: batches, members, idempotency keys ---- */

/* Idempotency key of kind ("job" / "batch"): 0 unknown, 1 known with this
 * fingerprint (target = its job / batch id), 2 known with another (target
 * set), -1 error. */
int sq_idem_check(db_conn *c, const char *kind, const char *key, const char *fp,
                  char target[ID_BUF]);
int sq_idem_put(db_conn *c, const char *kind, const char *key, const char *fp,
                const char *target);
/* store_ops.batch_submit in its own transaction; -1 with e->status 0 is a
 * database failure (db_fail). */
int sq_batch_submit(db_conn *c, const batch_new *n, char id[ID_BUF], int *replayed,
                    store_err *e);
int sq_batch_get(db_conn *c, const char *id, batch_row *b);
int64_t sq_batch_seq(db_conn *c, const char *id);
int sq_batch_list(db_conn *c, int64_t after_seq, int limit, batch_each_fn fn, void *ctx,
                  int *more);
int sq_batch_members(db_conn *c, int64_t seq, member_fn fn, void *ctx);
int sq_batch_cancel(db_conn *c, int64_t seq, int64_t *cancelled, int64_t *flagged);
int sq_queued_groups(db_conn *c, int limit, queued_fn fn, void *ctx);

/* ---- sqlite_queue.c: claims, leases, history, final states ---- */

int sq_queue_claim(srv_t *s, db_conn *c, claimed_job *j);
int sq_queue_unclaim(db_conn *c, const claimed_job *j);
int sq_queue_renew(srv_t *s, db_conn *c, const claimed_job *j, int *cancel);
/* Expires the leases this process does not own (see sqlite_queue.c). */
int sq_queue_expire(srv_t *s, db_conn *c, int *requeued, int *interrupted);
int sq_queue_write_history(db_conn *c, const claimed_job *j, const opt_progress *rows,
                           size_t n);
/* The final state with the result flags; 0, 1 lease lost, -1 error. */
int sq_queue_finish(db_conn *c, const claimed_job *j, const job_final *f, int bvh,
                    int image, int heatmap, int heatmap0);
int sq_queue_cancel(db_conn *c, const char *id);
int sq_history(db_conn *c, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
               void *ctx, uint64_t *got);

/* ---- sqlite_results.c: result files results/<job id>.bvh, .png, .heat.png ---- */

int sq_results_path(const srv_t *s, const char *id, int kind, char *buf, size_t len);
int sq_results_write_bvh(srv_t *s, const char *id, const bvh_t *t, const double offset[3],
                         char *err, size_t errlen);
int sq_results_write_png(srv_t *s, const char *id, int kind, const image_rgb *img, char *err,
                         size_t errlen);
/* fsync of results/; 0 or -1. */
int sq_results_sync(srv_t *s);
void sq_results_unlink(srv_t *s, const char *id);
/* Removes result files whose row does not claim them (crash leftovers). */
void sq_results_gc(srv_t *s, db_conn *c);

#endif
