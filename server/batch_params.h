/* batch_params.h - the body of POST /v1/batches:
 *
 *   {"mesh_ids": ["m_...", ...], "params": {...}, "overrides": {"m_...": {...}},
 *    "skip_done": false}
 *
 * params is a job request without mesh_id (POST /v1/jobs), checked by the
 * same parser (job_params.h) with the same caps; overrides[m] is merged into
 * params for mesh m (objects member by member, any other value replaces) and
 * the result checked again. Every mesh at most once (a duplicate is 422
 * naming it: each member is one row of the table, overrides are keyed by
 * mesh id); 1 to --max-batch-jobs meshes. Errors name the field by its path:
 * "mesh_ids[3]", "params.termination.max_iterations",
 * "overrides.m_....seed". */
#ifndef BVHOPTD_BATCH_PARAMS_H
#define BVHOPTD_BATCH_PARAMS_H

#include <cJSON.h>
#include <stddef.h>

#include "job_params.h"
#include "srv.h"
#include "util.h"

typedef struct bp_result {
    size_t n;
    char (*mesh_ids)[ID_BUF];
    char **params;          /* per mesh: effective parameters (JSON text, with mesh_id) */
    char **clamped;         /* per mesh: JSON array text of the fields lowered to a cap */
    char *request;          /* {"params","overrides","skip_done"} as the batch keeps it */
    int skip_done;
    char fingerprint[65];   /* SHA-256 of what the batch will run (Idempotency-Key) */
} bp_result;

/* Parses and checks len bytes of text. 0, or -1 with e (400 malformed JSON,
 * 422 otherwise). On failure nothing is left to free. */
int bp_parse(const char *text, size_t len, const srv_limits *lim, bp_result *out, jp_error *e);

void bp_free(bp_result *r);

#endif
