/* store.h - the daemon's one storage interface: meshes, jobs (which are
 * also the queue), cost histories and result blobs (the binary BVH, the
 * PNG images). Routes and workers use only this; two back ends implement it:
 *
 *  - store_sqlite.c: SQLite (WAL) + files under --data, the embedded default;
 *  - store_pg*.c:    PostgreSQL (--db postgresql://...), every byte in the
 *                    database, shared by many daemons.
 *
 * Every operation is one transaction of its own (none spans two calls), uses
 * the calling thread's connection, and returns -1 on a storage failure; the
 * caller then asks store_take_failure what kind it was (for the HTTP status).
 * Blobs are streamed both ways: no operation holds a whole mesh, BVH or image
 * in memory. */
#ifndef BVHOPTD_STORE_H
#define BVHOPTD_STORE_H

#include <cJSON.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include "bvh.h"
#include "image.h"
#include "optimize.h"
#include "service_limits.h"
#include "srv.h"
#include "upload.h"
#include "util.h"

typedef struct mesh_info {
    char id[ID_BUF];
    char sha256[65];
    char format[8];   /* "obj", "ply", "stl", "off" */
    char name[256];   /* multipart file name or "" */
    uint64_t bytes;
    uint32_t triangles, vertices, degenerate;
    double lo[3], hi[3];
    int64_t created;
} mesh_info;

/* An error with its HTTP answer (uploads and submissions). */
typedef struct store_err {
    unsigned status;
    char code[40];
    char field[40];
    char msg[400];
} store_err;

typedef struct job_row {
    int64_t seq;
    char id[ID_BUF];
    char mesh_id[ID_BUF];
    char status[16];
    char *params, *limits, *clamped, *result; /* JSON text (malloc'd), result may be NULL */
    char *error_code, *error_message;         /* may be NULL */
    int64_t created, started, finished;       /* ms; 0 = not yet */
    int cancel_requested;
    int has_progress;
    int64_t iteration;
    double cost, seconds;
    int bvh_file, image_file, heatmap_file;   /* the job has that result blob */
    int heatmap0_file;                        /* ... the built tree's heat map */
    int attempts, max_attempts;               /* runs started so far, and allowed */
    char batch_id[ID_BUF];                    /* the batch that created it, "" none */
} job_row;

void job_row_free(job_row *j);

/* A new job (POST /v1/jobs). */
typedef struct job_new {
    const char *mesh_id;   /* an existing mesh, or NULL with a staged upload */
    cJSON *effective;      /* effective parameters; a stored upload's mesh_id is added */
    const char *limits, *clamped;
    uint32_t max_queue;    /* 429 when this many are queued */
    int max_attempts;
    /* Idempotency-Key (NULL: none) and the request's fingerprint: a key seen
     * before with the same fingerprint makes job_submit store nothing, copy
     * the earlier job's id and set *replayed; with another fingerprint it is
     * 422 idempotency_key_reused. */
    const char *idem_key, *fingerprint;
    int *replayed;
} job_new;

/* ---- batches (POST /v1/batches) ---- */

/* One member of a new batch. */
typedef struct batch_item {
    const char *mesh_id;
    const char *params;    /* effective parameters (JSON text with mesh_id) */
    const char *clamped;   /* JSON array text */
} batch_item;

typedef struct batch_new {
    const char *request;   /* what the batch row keeps: {"params","overrides","skip_done"} */
    const char *limits;
    const batch_item *items;
    size_t n;
    int skip_done;         /* reuse a done job with the same mesh and parameters */
    uint32_t max_queue;    /* 429 when the new jobs would not fit */
    int max_attempts;
    const char *idem_key, *fingerprint; /* as job_new */
} batch_new;

typedef struct batch_row {
    int64_t seq;
    char id[ID_BUF];
    char *request, *limits;            /* JSON text (malloc'd) */
    int64_t total, created;            /* members; ms */
    int cancel_requested;
    int64_t counts[JOB_STATE_COUNT];   /* members by state (job_state_name order) */
    int64_t first_started, last_finished; /* ms over the members, 0 none */
    int64_t ran;                       /* final members that ran (started) */
    double run_seconds;                /* their summed run time (finished - started) */
} batch_row;

void batch_row_free(batch_row *b);

typedef void (*batch_each_fn)(void *ctx, const batch_row *b);
/* A member of a batch in order, with its mesh's name ("" none). */
typedef int (*member_fn)(void *ctx, const job_row *j, const char *mesh_name);
/* Queued jobs of one fair-share group: batch id, or NULL for single jobs. */
typedef void (*queued_fn)(void *ctx, const char *batch_id, int64_t queued);

/* A job a worker claimed: it holds the lease (seq, attempt) until it
 * finishes, unclaims, or the lease expires (then every write of it is
 * refused: store_finish returns 1). */
typedef struct claimed_job {
    int64_t seq;
    int attempt;       /* 1 for the first run */
    char id[ID_BUF];
    char mesh_id[ID_BUF];
    char *params;      /* malloc'd */
    int cancel_requested;
} claimed_job;

typedef struct job_final {
    const char *status;        /* done | failed | cancelled | interrupted */
    const char *result;        /* JSON or NULL */
    const char *error_code;    /* NULL for done */
    const char *error_message;
    const opt_progress *rows;  /* last history rows, written in the same transaction */
    size_t nrows;
    int has_progress;
    opt_progress progress;
} job_final;

/* What a done job stores with its final state (any member may be NULL). */
typedef struct job_outputs {
    const bvh_t *tree;
    const double *offset;
    const image_rgb *image, *heatmap, *heatmap_before;
} job_outputs;

enum { RES_BVH = 0, RES_PNG, RES_HEAT, RES_HEAT0 }; /* RES_HEAT0: the built tree's heat map */

/* Kinds of failure (store_take_failure). */
enum {
    SF_NONE = 0,
    SF_FULL,        /* the disk / database is full: 507 */
    SF_BUSY,        /* locked for too long: 503 + Retry-After */
    SF_UNAVAILABLE, /* the database cannot be reached: 503 + Retry-After */
    SF_IO,          /* read-only, I/O error, cannot open: 500 storage */
    SF_OTHER        /* anything else: 500 database */
};

/* A stored blob open for streaming. */
typedef struct store_blob store_blob;
struct store_blob {
    uint64_t size;
    /* Next bytes into buf (at most len): count, 0 at the end, -1 error. */
    ssize_t (*read)(store_blob *b, void *buf, size_t len);
    void (*close)(store_blob *b);
};

typedef void (*mesh_each_fn)(void *ctx, const mesh_info *mi);
typedef void (*job_each_fn)(void *ctx, const job_row *j);
/* One history row; return non-zero to stop (an error). */
typedef int (*hist_each_fn)(void *ctx, const opt_progress *row);

typedef struct store_ops {
    const char *name; /* "sqlite" or "postgresql" (the /metrics label) */
    /* How long an idle worker waits before it looks at the queue again (a
     * submission to this daemon wakes it at once; other daemons' are seen by
     * polling). */
    double poll_s;

    /* Start-up, from main before other threads: connect, create / migrate
     * the schema (refusing a newer version, naming both). 0; -2 with a
     * message when the configuration is the cause (bad URI, unreachable
     * server, wrong schema version: exit status 2); -1 otherwise. */
    int (*open)(srv_t *s, char *err, size_t errlen);
    /* After open: jobs left running by a dead daemon follow the expired
     * lease rule; files without rows are removed. Returns the number of jobs
     * recovered, -1 on error. */
    int (*recover)(srv_t *s);
    void (*close)(srv_t *s);

    /* 0 if this thread can talk to the store now, -1 (unavailable). */
    int (*ping)(srv_t *s);
    /* The kind (SF_*) of this thread's last failure, and forgets it; a short
     * reason goes to msg (never a password). */
    int (*take_failure)(srv_t *s, char *msg, size_t len);

    /* ---- meshes ---- */
    /* Stores a staged upload (meshstore_stage filled mi, no id yet): fills
     * mi->id; if the same bytes are stored already, fills mi from that mesh
     * and sets *existed. 0 or -1 with e. */
    int (*mesh_put)(srv_t *s, upload_t *u, mesh_info *mi, int *existed, store_err *e);
    int (*mesh_get)(srv_t *s, const char *id, mesh_info *mi); /* 1, 0 not found, -1 */
    int64_t (*mesh_seq)(srv_t *s, const char *id);            /* >0, 0 unknown, -1 */
    int (*mesh_list)(srv_t *s, int64_t after_seq, int limit, mesh_each_fn fn, void *ctx,
                     int *more);
    /* 1 deleted (mi filled), 0 not found, 2 used by queued / running jobs, -1. */
    int (*mesh_delete)(srv_t *s, const char *id, mesh_info *mi);
    /* A local file holding the mesh bytes, for loading: path filled; *temp = 1
     * when the caller must unlink it afterwards. 0, or -1 with err. */
    int (*mesh_fetch)(srv_t *s, const mesh_info *mi, char *path, size_t len, int *temp,
                      char *err, size_t errlen);

    /* ---- jobs ---- */
    /* One transaction: stores the upload u (when not NULL; mi staged) or
     * checks that n->mesh_id exists (mi filled), checks the queue length,
     * inserts the queued job (id written to id). 0, or -1 with e (404
     * mesh_not_found, 429 queue_full, 5xx). *existed as for mesh_put. */
    int (*job_submit)(srv_t *s, upload_t *u, mesh_info *mi, const job_new *n, char id[ID_BUF],
                      int *existed, store_err *e);
    int (*job_get)(srv_t *s, const char *id, job_row *j); /* 1, 0, -1 */
    int64_t (*job_seq)(srv_t *s, const char *id);
    /* Oldest first, seq > after_seq, optional status / mesh filters. 0 or -1. */
    int (*job_list)(srv_t *s, const char *status, const char *mesh_id, int64_t after_seq,
                    int limit, job_each_fn fn, void *ctx, int *more);
    /* Jobs by state, in job_state_name order (core/service_limits.h). */
    int (*job_counts)(srv_t *s, int64_t counts[JOB_STATE_COUNT]);
    /* DELETE: 1 a queued job was cancelled, 2 a running one was flagged, 0 final, -1. */
    int (*job_cancel)(srv_t *s, const char *id);
    /* Rows with iteration >= from, at most limit, in order. 0 or -1. */
    int (*history)(srv_t *s, int64_t seq, uint64_t from, uint64_t limit, hist_each_fn fn,
                   void *ctx, uint64_t *got);
    /* A result blob of job id (RES_*): 1 opened, 0 none, -1 error. */
    int (*blob_open)(srv_t *s, const char *id, int kind, store_blob **out);

    /* ---- batches ---- */
    /* One transaction: the Idempotency-Key (as job_submit: *replayed, id of
     * the earlier batch), every mesh exists (else 422 mesh_not_found naming
     * mesh_ids[i]), with skip_done the reusable done jobs, the queue length
     * (429 when the new jobs do not fit), then the batch, its queued jobs and
     * its members. 0, or -1 with e. */
    int (*batch_submit)(srv_t *s, const batch_new *n, char id[ID_BUF], int *replayed,
                        store_err *e);
    int (*batch_get)(srv_t *s, const char *id, batch_row *b); /* 1, 0, -1 */
    int64_t (*batch_seq)(srv_t *s, const char *id);
    /* Oldest first, seq > after_seq. 0 or -1. */
    int (*batch_list)(srv_t *s, int64_t after_seq, int limit, batch_each_fn fn, void *ctx,
                      int *more);
    /* The members in order (fn non-zero stops: -1). 0 or -1. */
    int (*batch_members)(srv_t *s, int64_t seq, member_fn fn, void *ctx);
    /* Flags the batch cancelled, cancels its queued jobs and flags its running
     * ones (their daemons stop them). Counts into *cancelled / *flagged. 0, -1. */
    int (*batch_cancel)(srv_t *s, int64_t seq, int64_t *cancelled, int64_t *flagged);
    /* Queued jobs per fair-share group, in claim order, at most limit groups. 0, -1. */
    int (*queued_groups)(srv_t *s, int limit, queued_fn fn, void *ctx);

    /* ---- the queue (workers) ---- */
    /* Claims the next queued job under a new lease: fair share (the group
     * served least recently, its oldest job; store.h, server/README.md).
     * 1, 0 none, -1. */
    int (*claim)(srv_t *s, claimed_job *j);
    /* Puts a claimed job back (shutdown began before it started). */
    int (*unclaim)(srv_t *s, const claimed_job *j);
    /* Renews the lease: 1 renewed (*cancel = cancel_requested), 0 lost, -1 error. */
    int (*renew)(srv_t *s, const claimed_job *j, int *cancel);
    /* Jobs whose lease expired: re-queued while attempts < max_attempts,
     * else interrupted. Counts added to *requeued / *interrupted. 0 or -1. */
    int (*expire)(srv_t *s, int *requeued, int *interrupted);
    /* Batched history rows (and the last as progress), fenced by the lease. 0 or -1. */
    int (*write_history)(srv_t *s, const claimed_job *j, const opt_progress *rows, size_t n);
    /* Stores the outputs (o may be NULL) and the final state in one commit:
     * 0 committed, 1 the lease was lost (nothing stored), -1 failure to
     * retry (nothing stored), -2 the outputs cannot be stored (err says why;
     * nothing stored: record the job failed without outputs). */
    int (*finish)(srv_t *s, const claimed_job *j, const job_final *f, const job_outputs *o,
                  char *err, size_t errlen);
} store_ops;

extern const store_ops store_sqlite_ops;
extern const store_ops store_pg_ops;

/* The back end for the configuration (--db given: PostgreSQL). */
const store_ops *store_select(const srv_t *s);

/* Final-state strings. */
int store_is_final(const char *status);

#endif
