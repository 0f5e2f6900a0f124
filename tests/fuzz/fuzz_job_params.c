/* fuzz_job_params.c - libFuzzer harness: the daemon's job-parameter parser
 * jp_parse (server/job_params.c, JSON body of POST /v1/jobs -> job_params).
 *
 * Each input is parsed as a body with and without a mesh_id requirement,
 * under the daemon's default caps. Checked beyond "no crash":
 * - a rejection has status 400 or 422, a code and a message, and leaves
 *   nothing to free;
 * - an accepted body gives parameters that pass job_params_check, and its
 *   effective parameters (with a mesh_id, as the daemon stores them) parse
 *   again as the worker parses them (no caps, mesh_id required) into the
 *   same effective parameters (cJSON_Compare: members and values). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "job_params.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FZ_MESH_ID "m_abcdefghijklmnopqrst"

static void fz_die(const char *what, const jp_error *e, const char *text)
{
    fprintf(stderr, "fuzz_job_params: check failed: %s", what);
    if (e)
        fprintf(stderr, " [status %u code '%s' field '%s': %s]", e->status, e->code, e->field,
                e->msg);
    if (text)
        fprintf(stderr, "\n  text: %s", text);
    fprintf(stderr, "\n");
    abort();
}

static void fz_check_rejection(const jp_result *r, const jp_error *e)
{
    if (e->status != 400 && e->status != 422)
        fz_die("rejection status is neither 400 nor 422", e, NULL);
    if (!e->code[0] || !e->msg[0])
        fz_die("rejection without a code or message", e, NULL);
    if (r->effective || r->clamped)
        fz_die("rejection left something to free", e, NULL);
}

static void fz_one(const uint8_t *data, size_t size, const srv_limits *lim, int need_mesh_id)
{
    static const srv_limits no_caps = {.max_image_side = 16384};
    jp_result r;
    jp_error e;
    if (jp_parse((const char *)data, size, lim, need_mesh_id, &r, &e)) {
        fz_check_rejection(&r, &e);
        return;
    }
    char err[256];
    if (!r.effective || !r.clamped)
        fz_die("accepted without effective parameters or clamped list", NULL, NULL);
    if (job_params_check(&r.p, err, sizeof err))
        fz_die(err, NULL, "accepted parameters fail job_params_check");
    if (need_mesh_id ? !r.mesh_id[0] : r.mesh_id[0] != 0)
        fz_die("mesh_id presence does not match need_mesh_id", NULL, NULL);
    if (!need_mesh_id)
        cJSON_AddStringToObject(r.effective, "mesh_id", FZ_MESH_ID);
    char *text = cJSON_PrintUnformatted(r.effective);
    if (!text) {
        jp_free(&r);
        return;
    }
    jp_result r2;
    jp_error e2;
    if (jp_parse(text, strlen(text), &no_caps, 1, &r2, &e2))
        fz_die("stored effective parameters are rejected by the worker's parse", &e2, text);
    /* Same members and values (the order of keys may differ: the daemon
     * appends mesh_id, the parser writes it first). */
    if (!cJSON_Compare(r.effective, r2.effective, 1)) {
        char *text2 = cJSON_PrintUnformatted(r2.effective);
        fprintf(stderr, "  again: %s\n", text2 ? text2 : "?");
        cJSON_free(text2);
        fz_die("effective parameters change when parsed again", NULL, text);
    }
    cJSON_free(text);
    jp_free(&r2);
    jp_free(&r);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    srv_limits lim;
    memset(&lim, 0, sizeof lim);
    lim.max_upload_bytes = 256ull << 20;
    lim.max_json_bytes = 1u << 20;
    lim.max_triangles = 10000000;
    lim.max_time_limit_s = 60;
    lim.max_iterations = 1000000;
    lim.max_image_side = 4096;
    lim.max_threads = 2;
    lim.max_queue = 1000;
    lim.max_connections = 512;
    lim.conn_timeout_s = 30;
    fz_one(data, size, &lim, 1);
    fz_one(data, size, &lim, 0);
    return 0;
}
