/* batch_params.c - POST /v1/batches bodies (see batch_params.h). */
#include "batch_params.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "json_util.h"
#include "sha256.h"

static int fail(jp_error *e, const char *code, const char *field, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static int fail(jp_error *e, const char *code, const char *field, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    jp_vfail(e, code, field, fmt, ap);
    va_end(ap);
    return -1;
}

/* A job parameter error with its field put under prefix ("params", "overrides.m_..."). */
static int prefixed(jp_error *e, const char *prefix)
{
    char f[sizeof e->field + 128];
    snprintf(f, sizeof f, "%s%s%s", prefix, e->field[0] ? "." : "", e->field);
    snprintf(e->field, sizeof e->field, "%.127s", f);
    return -1;
}

/* Copies of a into b, member by member for objects (recursively), any other
 * value of b replacing a's. NULL when out of memory. */
static cJSON *merged(const cJSON *a, const cJSON *b)
{
    if (!b)
        return cJSON_Duplicate(a, 1);
    if (!cJSON_IsObject(a) || !cJSON_IsObject(b))
        return cJSON_Duplicate(b, 1);
    cJSON *o = cJSON_Duplicate(a, 1);
    for (const cJSON *it = b->child; o && it; it = it->next) {
        cJSON *m = merged(cJSON_GetObjectItemCaseSensitive(o, it->string), it);
        if (!m) {
            cJSON_Delete(o);
            return NULL;
        }
        if (cJSON_GetObjectItemCaseSensitive(o, it->string))
            cJSON_ReplaceItemInObjectCaseSensitive(o, it->string, m);
        else
            cJSON_AddItemToObject(o, it->string, m);
    }
    return o;
}

/* Checks params (an object without mesh_id) as a job request for mesh_id:
 * 0 with *eff / *clamped JSON texts, -1 with e (field not yet prefixed). */
static int check_job(const cJSON *params, const char *mesh_id, const srv_limits *lim,
                     char **eff, char **clamped, jp_error *e)
{
    cJSON *req = cJSON_Duplicate(params, 1);
    if (!req || !cJSON_AddStringToObject(req, "mesh_id", mesh_id)) {
        cJSON_Delete(req);
        return fail(e, "internal", "", "out of memory");
    }
    jp_result jp;
    int rc = jp_from_json(req, lim, 1, &jp, e);
    cJSON_Delete(req);
    if (rc)
        return -1;
    if (eff)
        *eff = cJSON_PrintUnformatted(jp.effective);
    if (clamped)
        *clamped = cJSON_PrintUnformatted(jp.clamped);
    jp_free(&jp);
    if ((eff && !*eff) || (clamped && !*clamped))
        return fail(e, "internal", "", "out of memory");
    return 0;
}

/* Checks the keys of the top-level object: known ones, each once. */
static int check_top(const cJSON *root, jp_error *e)
{
    static const char *const known[] = {"mesh_ids", "params", "overrides", "skip_done", NULL};
    unsigned seen = 0;
    for (const cJSON *it = root->child; it; it = it->next) {
        int k = 0;
        while (known[k] && strcmp(known[k], it->string))
            k++;
        if (!known[k])
            return fail(e, "unknown_field", it->string,
                        "unknown field '%.64s' (allowed: mesh_ids, params, overrides, "
                        "skip_done)",
                        it->string);
        if (seen & (1u << k))
            return fail(e, "duplicate_field", it->string, "field '%s' appears more than once",
                        it->string);
        seen |= 1u << k;
    }
    return 0;
}

static int parse_ids(const cJSON *ids, const srv_limits *lim, bp_result *out, jp_error *e)
{
    if (!ids)
        return fail(e, "missing_field", "mesh_ids", "'mesh_ids' is required: the meshes to run");
    if (!cJSON_IsArray(ids))
        return fail(e, "invalid_type", "mesh_ids", "'mesh_ids' must be an array of mesh ids");
    int n = cJSON_GetArraySize(ids);
    if (n == 0)
        return fail(e, "invalid_value", "mesh_ids", "'mesh_ids' is empty: name at least one mesh");
    if ((uint64_t)n > lim->max_batch_jobs)
        return fail(e, "too_many_meshes", "mesh_ids",
                    "'mesh_ids' names %d meshes; a batch holds at most %u (--max-batch-jobs)",
                    n, lim->max_batch_jobs);
    out->n = (size_t)n;
    out->mesh_ids = calloc((size_t)n, sizeof *out->mesh_ids);
    out->params = calloc((size_t)n, sizeof *out->params);
    out->clamped = calloc((size_t)n, sizeof *out->clamped);
    if (!out->mesh_ids || !out->params || !out->clamped)
        return fail(e, "internal", "", "out of memory");
    size_t i = 0;
    for (const cJSON *it = ids->child; it; it = it->next, i++) {
        char f[40];
        snprintf(f, sizeof f, "mesh_ids[%zu]", i);
        if (!cJSON_IsString(it) || !util_id_valid('m', it->valuestring))
            return fail(e, "invalid_value", f, "'%s' must be a mesh id (m_ and 20 of a-z, 2-7)",
                        f);
        memcpy(out->mesh_ids[i], it->valuestring, ID_BUF);
    }
    /* duplicates: the rule is "each mesh at most once"; O(n^2) over at most the cap */
    for (i = 1; i < out->n; i++)
        for (size_t k = 0; k < i; k++)
            if (!strcmp(out->mesh_ids[i], out->mesh_ids[k])) {
                char f[40];
                snprintf(f, sizeof f, "mesh_ids[%zu]", i);
                return fail(e, "duplicate_mesh", f,
                            "mesh %s appears twice (mesh_ids[%zu] and mesh_ids[%zu]); a batch "
                            "runs each mesh once (use overrides, or another batch)",
                            out->mesh_ids[i], k, i);
            }
    return 0;
}

/* overrides: an object keyed by the batch's mesh ids, each value an object. */
static int check_overrides(const cJSON *ov, const bp_result *out, jp_error *e)
{
    if (!cJSON_IsObject(ov))
        return fail(e, "invalid_type", "overrides",
                    "'overrides' must be an object keyed by mesh id");
    for (const cJSON *it = ov->child; it; it = it->next) {
        char f[128];
        snprintf(f, sizeof f, "overrides.%.64s", it->string);
        size_t k = 0;
        while (k < out->n && strcmp(out->mesh_ids[k], it->string))
            k++;
        if (k == out->n)
            return fail(e, "unknown_mesh", f, "'%s': %.64s is not one of mesh_ids", f,
                        it->string);
        if (!cJSON_IsObject(it))
            return fail(e, "invalid_type", f, "'%s' must be an object (job parameters)", f);
        for (const cJSON *d = it->next; d; d = d->next)
            if (!strcmp(d->string, it->string))
                return fail(e, "duplicate_field", f, "field '%s' appears more than once", f);
    }
    return 0;
}

static int parse_root(const cJSON *root, const srv_limits *lim, bp_result *out, jp_error *e)
{
    if (!cJSON_IsObject(root))
        return fail(e, "invalid_type", "", "the body must be a JSON object");
    if (check_top(root, e))
        return -1;
    const cJSON *params = cJSON_GetObjectItemCaseSensitive(root, "params");
    const cJSON *ov = cJSON_GetObjectItemCaseSensitive(root, "overrides");
    const cJSON *skip = cJSON_GetObjectItemCaseSensitive(root, "skip_done");
    if (parse_ids(cJSON_GetObjectItemCaseSensitive(root, "mesh_ids"), lim, out, e))
        return -1;
    if (params && cJSON_IsNull(params))
        params = NULL;
    if (params && !cJSON_IsObject(params))
        return fail(e, "invalid_type", "params", "'params' must be an object (job parameters)");
    if (params && cJSON_GetObjectItemCaseSensitive(params, "mesh_id"))
        return fail(e, "unknown_field", "params.mesh_id",
                    "'params.mesh_id' is not allowed: mesh_ids names the meshes");
    if (ov && cJSON_IsNull(ov))
        ov = NULL;
    if (ov && check_overrides(ov, out, e))
        return -1;
    if (skip && !cJSON_IsNull(skip) && !cJSON_IsBool(skip))
        return fail(e, "invalid_type", "skip_done", "'skip_done' must be true or false");
    out->skip_done = cJSON_IsTrue(skip);

    cJSON *empty = cJSON_CreateObject();
    const cJSON *base = params ? params : empty;
    /* the common parameters alone first, so their errors say params.* */
    if (!empty || check_job(base, out->mesh_ids[0], lim, NULL, NULL, e)) {
        cJSON_Delete(empty);
        return empty ? prefixed(e, "params") : fail(e, "internal", "", "out of memory");
    }
    int rc = 0;
    for (size_t i = 0; i < out->n && !rc; i++) {
        const cJSON *o = ov ? cJSON_GetObjectItemCaseSensitive(ov, out->mesh_ids[i]) : NULL;
        char pre[96];
        snprintf(pre, sizeof pre, "overrides.%s", out->mesh_ids[i]);
        if (o && check_job(o, out->mesh_ids[i], lim, NULL, NULL, e)) {
            rc = prefixed(e, pre);
            break;
        }
        cJSON *m = merged(base, o);
        if (!m) {
            rc = fail(e, "internal", "", "out of memory");
            break;
        }
        if (check_job(m, out->mesh_ids[i], lim, &out->params[i], &out->clamped[i], e))
            rc = prefixed(e, o ? pre : "params");
        cJSON_Delete(m);
    }
    if (!rc) {
        cJSON *keep = cJSON_CreateObject();
        if (keep) {
            cJSON_AddItemToObject(keep, "params", cJSON_Duplicate(base, 1));
            cJSON_AddItemToObject(keep, "overrides",
                                  ov ? cJSON_Duplicate(ov, 1) : cJSON_CreateObject());
            cJSON_AddBoolToObject(keep, "skip_done", out->skip_done);
            out->request = cJSON_PrintUnformatted(keep);
            cJSON_Delete(keep);
        }
        if (!out->request)
            rc = fail(e, "internal", "", "out of memory");
    }
    cJSON_Delete(empty);
    if (rc)
        return -1;
    srv_sha256 h;
    srv_sha256_init(&h);
    srv_sha256_update(&h, out->skip_done ? "skip_done\n" : "run_all\n", out->skip_done ? 10 : 8);
    for (size_t i = 0; i < out->n; i++) {
        srv_sha256_update(&h, out->params[i], strlen(out->params[i]));
        srv_sha256_update(&h, "\n", 1);
    }
    srv_sha256_final_hex(&h, out->fingerprint);
    return 0;
}

int bp_parse(const char *text, size_t len, const srv_limits *lim, bp_result *out, jp_error *e)
{
    memset(out, 0, sizeof *out);
    memset(e, 0, sizeof *e);
    e->position = -1;
    cJSON *root = json_parse_body(text, len, e);
    if (!root)
        return -1;
    int rc = parse_root(root, lim, out, e);
    cJSON_Delete(root);
    if (rc)
        bp_free(out);
    return rc;
}

void bp_free(bp_result *r)
{
    for (size_t i = 0; i < r->n; i++) {
        if (r->params)
            free(r->params[i]);
        if (r->clamped)
            free(r->clamped[i]);
    }
    free(r->params);
    free(r->clamped);
    free(r->mesh_ids);
    free(r->request);
    memset(r, 0, sizeof *r);
}
