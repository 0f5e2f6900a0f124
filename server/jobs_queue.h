/* jobs_queue.h - the job queue, which is the jobs table: claiming the oldest
 * queued job, batched history writes, final states, cancel flags, and the
 * recovery at start (jobs left `running` by a crash become `interrupted`).
 *
 * Restart policy: a job that was running when the daemon stopped (signal) or
 * died (kill -9, crash) is marked `interrupted`, never re-queued: re-running
 * it could loop forever on a job that kills the daemon, and its history up to
 * the interruption is kept for inspection. Queued jobs stay queued and run
 * after the restart. A client resubmits an interrupted job if it wants. */
#ifndef BVHOPTD_JOBS_QUEUE_H
#define BVHOPTD_JOBS_QUEUE_H

#include <stddef.h>
#include <stdint.h>

#include "db.h"
#include "optimize.h"
#include "util.h"

typedef struct claimed_job {
    int64_t seq;
    char id[ID_BUF];
    char mesh_id[ID_BUF];
    char *params; /* malloc'd */
    int cancel_requested;
} claimed_job;

/* Moves the oldest queued job to running. 1 claimed, 0 none, -1 error. */
int queue_claim(db_conn *c, claimed_job *j);
/* Puts a claimed job back (shutdown began between claim and start). */
int queue_unclaim(db_conn *c, int64_t seq);

/* One transaction: inserts the rows (duplicates ignored) and records the
 * last one as the job's progress. 0 or -1 (nothing written). */
int queue_write_history(db_conn *c, int64_t seq, const opt_progress *rows, size_t n);

typedef struct job_final {
    const char *status;        /* done | failed | cancelled | interrupted */
    const char *result;        /* JSON or NULL */
    const char *error_code;    /* NULL for done */
    const char *error_message;
    int bvh_file, image_file, heatmap_file;
    const opt_progress *rows;  /* last history rows, written in the same transaction */
    size_t nrows;
    int has_progress;
    opt_progress progress;
} job_final;

int queue_finish(db_conn *c, int64_t seq, const job_final *f);

/* 1 if cancel was requested for the job. */
int queue_cancel_requested(db_conn *c, int64_t seq);

/* DELETE /v1/jobs/{id}: a queued job is cancelled at once (returns 1); a
 * running one gets cancel_requested (returns 2); 0 when it is final. */
int queue_cancel(db_conn *c, const char *id);

/* At start: running -> interrupted. Returns how many, or -1. */
int queue_recover(db_conn *c);

#endif
