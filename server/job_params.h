/* job_params.h - job parameters as JSON (POST /v1/jobs) <-> core job_params.
 *
 * The fields, their nesting, types, ranges and defaults are the rows of
 * core/params_table.h (the CLI's options come from the same rows);
 * schema/job_request.schema.json documents them (a test compares). The
 * parser is strict: unknown fields, duplicate keys, wrong types, non-integers
 * where integers are expected, non-finite numbers and out-of-range values are
 * all rejected with 422 naming the field by its dotted path. null means
 * "the default". Server caps (srv_limits) are applied here: the time limit,
 * the iteration count and the thread count are lowered to the cap (and listed
 * in `clamped`); an image larger than the cap is rejected. Enum names are
 * case-sensitive (`"MEDIAN"` is 422 naming the field).
 *
 * The effective parameters (every field filled in, caps applied) are written
 * back as JSON; that is what the database stores and what the worker parses
 * again (with the same function) to run the job. On failure the functions
 * leave nothing to free. */
#ifndef BVHOPTD_JOB_PARAMS_H
#define BVHOPTD_JOB_PARAMS_H

#include <cJSON.h>
#include <stdarg.h>

#include "job.h"
#include "srv.h"
#include "util.h"

typedef struct jp_error {
    unsigned status;  /* 400 or 422 */
    char code[40];    /* "invalid_json", "unknown_field", "duplicate_field", "invalid_type",
                         "out_of_range", "invalid_value", "missing_field" */
    char field[128];  /* dotted path, "" when none */
    char msg[400];
    long position;    /* malformed JSON: byte offset, else -1 */
    int line, col;
} jp_error;

typedef struct jp_result {
    job_params p;             /* ready for job_run (callbacks not set) */
    char mesh_id[ID_BUF];     /* "" when absent and not required */
    cJSON *effective;         /* owned: the effective parameters */
    cJSON *clamped;           /* owned: array of field paths lowered to a cap */
} jp_result;

/* Parses text (len bytes). need_mesh_id: 1 = mesh_id required, 0 = forbidden
 * (multipart submissions bring their own mesh). 0 on success, -1 with *e. */
int jp_parse(const char *text, size_t len, const srv_limits *lim, int need_mesh_id,
             jp_result *out, jp_error *e);

/* As jp_parse on an already parsed tree. */
int jp_from_json(const cJSON *root, const srv_limits *lim, int need_mesh_id, jp_result *out,
                 jp_error *e);

void jp_free(jp_result *r);

/* Fills e with a 422 error: code, field (dotted path, "" for none) and the
 * message of fmt. Returns -1. */
int jp_vfail(jp_error *e, const char *code, const char *field, const char *fmt, va_list ap);

/* The caps as reported in a job: {"max_time_limit_s", "max_iterations", ...}. */
cJSON *jp_limits_json(const srv_limits *lim);

#endif
