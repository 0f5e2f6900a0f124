/* routes.h - the handlers of the route table (routes.c) and helpers they share. */
#ifndef BVHOPTD_ROUTES_H
#define BVHOPTD_ROUTES_H

#include <stdint.h>

#include "db.h"
#include "http.h"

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

/* routes_results.c */
void h_job_history(req_t *r);
void h_job_bvh(req_t *r);
void h_job_render(req_t *r);
void h_job_image(req_t *r);
void h_job_heatmap(req_t *r);

/* This thread's database connection, or NULL after answering 503. */
db_conn *route_db(req_t *r);

/* ?limit= (default def, 1..max). 0, or -1 after answering 400. */
int route_limit(req_t *r, int def, int max, int *out);

/* ?after= cursor of a list: the sequence number of the id it names (kind 'm'
 * or 'j', looked up with seq), 0 when absent. 0, or -1 after answering 400
 * (unknown id) or the database error. */
int route_after(req_t *r, db_conn *c, char kind, int64_t (*seq)(db_conn *, const char *),
                int64_t *out);

/* Answers 200 with page object o whose array arr was filled by a store's list
 * call: adds "next" (the last item's id when more follow, else null). */
void route_send_page(req_t *r, cJSON *o, cJSON *arr, int more);

/* An unsigned integer query parameter (absent -> def). 0, or -1 after 400. */
int route_u64(req_t *r, const char *key, uint64_t def, uint64_t *out);

/* Answers a database failure after a rollback (db_take_failure): 507 disk
 * full, 503 + Retry-After busy, 500 storage (read-only, I/O error), else 500. */
void route_db_error(req_t *r);

/* Answers a file-system failure (errno en while doing `what`): 507 when the
 * disk is full (ENOSPC, EDQUOT), else 500 storage with the reason. */
void route_storage_error(req_t *r, int en, const char *what);

#endif
