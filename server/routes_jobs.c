/* routes_jobs.c - POST/GET /v1/jobs, GET/DELETE /v1/jobs/{id}. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "job_params.h"
#include "faultpt.h"
#include "jobstore.h"
#include "meshstore.h"
#include "routes.h"
#include "running.h"
#include "sha256.h"
#include "util.h"
#include "service_limits.h"
#include "worker.h"

/* How long DELETE waits for a running job to stop before answering 202. */
#define CANCEL_WAIT_S 2.0

/* status 0: 200 when the job is final, 202 while it still runs. */
static void send_job(req_t *r, const char *id, unsigned status, int location, int replayed)
{
    job_row j;
    int rc = r->s->st->job_get(r->s, id, &j);
    if (rc != 1) {
        route_db_error(r);
        return;
    }
    if (status == 0)
        status = store_is_final(j.status) ? 200 : 202;
    struct MHD_Response *resp = http_json_response(jobstore_json(r->s, &j));
    if (resp && location) {
        char loc[64];
        snprintf(loc, sizeof loc, "/v1/jobs/%s", id);
        MHD_add_response_header(resp, "Location", loc);
    }
    if (resp && replayed)
        MHD_add_response_header(resp, "Idempotent-Replayed", "true");
    job_row_free(&j);
    http_send(r, status, resp);
}

void h_job_submit(req_t *r)
{
    srv_t *s = r->s;
    int multipart = r->in == IN_MULTIPART;
    if (multipart && !r->have_mesh) {
        http_error(r, 422, "missing_part", "mesh",
                   "a multipart job submission needs a 'mesh' part (and optionally 'params')");
        return;
    }
    const char *key;
    if (route_idem_key(r, &key))
        return;
    const char *text = membuf_text(&r->json);
    size_t len = r->json.len;
    if (multipart && !r->have_params)
        text = "{}", len = 2;
    jp_result jp;
    jp_error je;
    if (jp_parse(text, len, &s->lim, !multipart, &jp, &je)) {
        send_jp_error(r, &je);
        return;
    }
    mesh_info mi;
    store_err se;
    if (multipart && meshstore_stage(s, &r->up, http_query(r, "format"), &mi, &se)) {
        jp_free(&jp);
        route_store_err(r, &se);
        return;
    }
    if (route_store(r)) {
        jp_free(&jp);
        return;
    }
    char *clamped = cJSON_PrintUnformatted(jp.clamped);
    cJSON *lim = jp_limits_json(&s->lim);
    char *limits_txt = lim ? cJSON_PrintUnformatted(lim) : NULL;
    cJSON_Delete(lim);
    int existed = 1, rc = -1, replayed = 0;
    char job_id[ID_BUF], fp[65] = "";
    char *eff = key ? cJSON_PrintUnformatted(jp.effective) : NULL;
    if (eff) { /* what the job will run: its parameters and its mesh (id, or content) */
        srv_sha256 h;
        srv_sha256_init(&h);
        srv_sha256_update(&h, eff, strlen(eff));
        srv_sha256_update(&h, "\n", 1);
        const char *mesh = multipart ? mi.sha256 : jp.mesh_id;
        srv_sha256_update(&h, mesh, strlen(mesh));
        srv_sha256_final_hex(&h, fp);
        free(eff);
    }
    if (clamped && limits_txt && (!key || fp[0])) {
        job_new n = {multipart ? NULL : jp.mesh_id, jp.effective, limits_txt, clamped,
                     s->lim.max_queue, s->cfg.max_attempts, key, fp, &replayed};
        rc = s->st->job_submit(s, multipart ? &r->up : NULL, &mi, &n, job_id, &existed, &se);
    } else {
        store_seterr(&se, 500, "internal", NULL, "out of memory");
    }
    free(limits_txt);
    free(clamped);
    jp_free(&jp);
    if (rc) {
        route_store_err(r, &se);
        return;
    }
    if (replayed) {
        util_log("job %s: Idempotency-Key replayed", job_id);
        send_job(r, job_id, 202, 1, 1);
        return;
    }
    faultpt("job_committed");
    if (!existed)
        util_log("mesh %s stored: %s, %u triangles, %llu bytes", mi.id, mi.format, mi.triangles,
                 (unsigned long long)mi.bytes);
    util_log("job %s queued (mesh %s)", job_id, mi.id);
    worker_notify(s);
    send_job(r, job_id, 202, 1, 0);
}

typedef struct list_ctx {
    srv_t *s;
    cJSON *arr;
} list_ctx;

static void add_job(void *ctx, const job_row *j)
{
    list_ctx *lc = ctx;
    cJSON_AddItemToArray(lc->arr, jobstore_json(lc->s, j));
}

void h_job_list(req_t *r)
{
    int limit;
    if (route_limit(r, 50, 500, &limit))
        return;
    const char *status = http_query(r, "status"), *mesh = http_query(r, "mesh_id");
    if (status) {
        if (!job_state_valid(status)) {
            char names[128];
            http_error(r, 400, "invalid_parameter", "status", "'status' must be one of %s",
                       job_state_list(names, sizeof names));
            return;
        }
    }
    if (mesh && !util_id_valid('m', mesh)) {
        http_error(r, 400, "invalid_parameter", "mesh_id", "'mesh_id' is not a mesh id");
        return;
    }
    if (route_store(r))
        return;
    int64_t after;
    if (route_after(r, 'j', r->s->st->job_seq, &after))
        return;
    cJSON *o = cJSON_CreateObject();
    cJSON *arr = cJSON_AddArrayToObject(o, "jobs");
    int more;
    list_ctx lc = {r->s, arr};
    if (!arr || r->s->st->job_list(r->s, status, mesh, after, limit, add_job, &lc, &more)) {
        cJSON_Delete(o);
        route_db_error(r);
        return;
    }
    route_send_page(r, o, arr, more);
}

void h_job_get(req_t *r)
{
    job_row j;
    if (!route_job(r, &j))
        return;
    http_send_json(r, 200, jobstore_json(r->s, &j));
    job_row_free(&j);
}

/* Polls the row until the job is final or timeout_s passed. */
static void wait_final_elsewhere(srv_t *s, const char *id, double timeout_s)
{
    double end = util_mono() + timeout_s;
    while (util_mono() < end) {
        job_row j;
        int rc = s->st->job_get(s, id, &j);
        int final = rc == 1 && store_is_final(j.status);
        job_row_free(&j);
        if (rc != 1 || final)
            return;
        struct timespec ts = {0, 50 * 1000000L};
        nanosleep(&ts, NULL);
    }
}

void h_job_cancel(req_t *r)
{
    job_row j;
    if (!route_job(r, &j))
        return;
    char id[ID_BUF];
    memcpy(id, j.id, ID_BUF);
    int final = store_is_final(j.status);
    char st[16];
    snprintf(st, sizeof st, "%s", j.status);
    job_row_free(&j);
    if (final) {
        http_error(r, 409, "job_finished", NULL, "job %s already finished (%s)", id, st);
        return;
    }
    int rc = r->s->st->job_cancel(r->s, id);
    if (rc < 0) {
        route_db_error(r);
        return;
    }
    if (rc == 1) {
        util_log("job %s cancelled (was queued)", id);
        send_job(r, id, 200, 0, 0);
        return;
    }
    if (rc == 2) {
        /* here: stopped at once; in another daemon: its lease renewal sees the flag */
        if (running_cancel(r->s->running, id, CANCEL_USER))
            worker_wait_final(r->s, id, CANCEL_WAIT_S);
        else
            wait_final_elsewhere(r->s, id, CANCEL_WAIT_S);
        send_job(r, id, 0, 0, 0);
        return;
    }
    send_job(r, id, 200, 0, 0); /* it finished meanwhile */
}
