/* routes.h - the handlers of the route table (routes.c) and helpers they share. */
#ifndef BVHOPTD_ROUTES_H
#define BVHOPTD_ROUTES_H

#include <stdint.h>

#include "http.h"
#include "job_params.h"
#include "store.h"

/* routes_misc.c */
void h_healthz(req_t *r);
void h_metrics(req_t *r);

/* routes_meshes.c */
void h_mesh_upload(req_t *r);
void h_mesh_list(req_t *r);
void h_mesh_get(req_t *r);
void h_mesh_delete(req_t *r);

/* routes_jobs.c */
void h_job_submit(req_t *r);
void h_job_list(req_t *r);
void h_job_get(req_t *r);
void h_job_cancel(req_t *r);

/* routes_batches.c */
void h_batch_submit(req_t *r);
void h_batch_list(req_t *r);
void h_batch_get(req_t *r);
void h_batch_cancel(req_t *r);
void h_batch_table(req_t *r);

/* The Idempotency-Key header (POST /v1/jobs, /v1/batches): *key NULL when
 * absent. 0, or -1 after answering 400 (not 1..255 visible ASCII). */
int route_idem_key(req_t *r, const char **key);

/* routes_results.c */
void h_job_history(req_t *r);
void h_job_bvh(req_t *r);
void h_job_render(req_t *r);
void h_job_image(req_t *r);
void h_job_heatmap(req_t *r);
void h_job_heatmap_before(req_t *r);

/* routes_events.c: Server-Sent Events of a job */
void h_job_events(req_t *r);

/* routes_ui.c: the dashboard's files and the JSON Schemas */
void h_ui_index(req_t *r);
void h_ui_asset(req_t *r);
void h_schema(req_t *r);


/* 0 when the store can be reached from this thread; -1 after answering 503
 * database_unavailable (with Retry-After). */
int route_store(req_t *r);

/* 1 if {id} names a job / a batch (row filled), else 0 after answering 503
 * (store unreachable), 404 not_found or the database error. */
int route_job(req_t *r, job_row *j);
int route_batch(req_t *r, batch_row *b);

/* ?limit= (default def, 1..max). 0, or -1 after answering 400. */
int route_limit(req_t *r, int def, int max, int *out);

/* ?after= cursor of a list: the sequence number of the id it names (kind 'm',
 * 'j' or 'b', looked up with seq), 0 when absent. 0, or -1 after answering 400
 * (unknown id) or the database error. */
int route_after(req_t *r, char kind, int64_t (*seq)(srv_t *, const char *), int64_t *out);

/* Answers 200 with page object o whose array arr was filled by a store's list
 * call: adds "next" (the last item's id when more follow, else null). */
void route_send_page(req_t *r, cJSON *o, cJSON *arr, int more);

/* An unsigned integer query parameter (absent -> def). 0, or -1 after 400. */
int route_u64(req_t *r, const char *key, uint64_t def, uint64_t *out);

/* Answers the store's last failure (store_ops.take_failure): 507 full, 503 +
 * Retry-After busy or unreachable, 500 storage (read-only, I/O error), else 500. */
void route_db_error(req_t *r);

/* Answers a job-parameter error (job_params.h, batch_params.h): its status,
 * code and field, and the position of malformed JSON. */
void send_jp_error(req_t *r, const jp_error *e);

/* Answers a store_err (upload and submission failures). */
void route_store_err(req_t *r, const store_err *e);

/* Answers a file-system failure (errno en while doing `what`): 507 when the
 * disk is full (ENOSPC, EDQUOT), else 500 storage with the reason. */
void route_storage_error(req_t *r, int en, const char *what);

#endif
