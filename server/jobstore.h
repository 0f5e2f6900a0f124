/* jobstore.h - job rows: insert, lookup, list, state changes, and the job
 * object of the API. The jobs table is also the queue (jobs_queue.c). */
#ifndef BVHOPTD_JOBSTORE_H
#define BVHOPTD_JOBSTORE_H

#include <cJSON.h>
#include <stdint.h>

#include "db.h"
#include "srv.h"
#include "util.h"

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
    int bvh_file, image_file, heatmap_file;
} job_row;

void job_row_free(job_row *j);

/* 1 found, 0 not found, -1 error. id must be valid. */
int jobstore_get(db_conn *c, const char *id, job_row *j);

/* Pagination cursor: the job's seq, 0 unknown, -1 error. */
int64_t jobstore_seq(db_conn *c, const char *id);

/* Appends up to limit job objects (oldest first, seq > after_seq, optional
 * status / mesh filters) to arr; *more = 1 when more follow. 0 or -1. */
int jobstore_list(srv_t *s, db_conn *c, const char *status, const char *mesh_id,
                  int64_t after_seq, int limit, cJSON *arr, int *more);

/* The API's job object. Live progress of a running job comes from the
 * running set (newer than the last flushed row). */
cJSON *jobstore_json(srv_t *s, const job_row *j);

/* Inserts a queued job (inside the caller's transaction when there is one). */
int jobstore_insert(db_conn *c, const char *id, const char *mesh_id, const char *params,
                    const char *limits, const char *clamped, int64_t created);

/* Number of queued jobs; -1 on error. */
int64_t jobstore_count_status(db_conn *c, const char *status);

/* 1 if queued or running jobs use the mesh, 0 if none, -1 on error. */
int jobstore_mesh_in_use(db_conn *c, const char *mesh_id);

/* Final-state strings. */
int jobstore_is_final(const char *status);

#endif
