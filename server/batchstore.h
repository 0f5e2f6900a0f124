/* batchstore.h - the API's batch object and the evaluation table of a
 * batch, built from the rows of either back end (store.h). */
#ifndef BVHOPTD_BATCHSTORE_H
#define BVHOPTD_BATCHSTORE_H

#include <cJSON.h>
#include <stddef.h>

#include "store.h"

/* Status of a batch from its counts: queued (nothing started), running,
 * then done (every member done), cancelled (DELETE, all final) or failed
 * (all final, some not done). */
const char *batch_status(const batch_row *b);
/* 1 when every member reached a final state. */
int batch_final(const batch_row *b);

/* The batch object (schema/batch.schema.json): counts per state, progress,
 * ETA from the finished jobs (now_ms: this daemon's clock), parameters,
 * limits, times, links. job_ids (may be NULL: the listing) is added as
 * "jobs" (taken). */
cJSON *batch_json(const batch_row *b, cJSON *job_ids, int64_t now_ms);

/* The columns of the table, in order (NULL-terminated; the JSON rows' keys
 * and the CSV header). */
extern const char *const batch_table_columns[];

/* One row of the table for a member (its job row and mesh name): every
 * number is the job's own (from its result), change_pct from those. */
cJSON *batch_table_row(const job_row *j, const char *mesh_name);

/* A row as one CSV line (keys in batch_table_columns order, numbers in the
 * same text as the JSON answers, null = empty, text
 * quoted when needed) appended to *buf. 0 or -1 (out of memory). */
int batch_table_csv_row(const cJSON *row, char **buf, size_t *len, size_t *cap);

#endif
