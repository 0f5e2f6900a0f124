/* job_params.c - strict JSON -> job_params with server caps, and the
 * effective parameters back to JSON (see job_params.h); both walk core's
 * parameter table (params.h), so names, types, ranges and defaults are the
 * table's. */
#include "job_params.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "json_util.h"
#include "params.h"

typedef struct ctx {
    jp_error *e;
    const srv_limits *lim;
    cJSON *clamped;
} ctx;

static int fail(ctx *c, const char *code, const char *field, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

int jp_vfail(jp_error *e, const char *code, const char *field, const char *fmt, va_list ap)
{
    e->status = 422;
    snprintf(e->code, sizeof e->code, "%s", code);
    snprintf(e->field, sizeof e->field, "%s", field);
    vsnprintf(e->msg, sizeof e->msg, fmt, ap);
    return -1;
}

static int fail(ctx *c, const char *code, const char *field, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    jp_vfail(c->e, code, field, fmt, ap);
    va_end(ap);
    return -1;
}

static void join(char *out, size_t len, const char *path, const char *key)
{
    snprintf(out, len, "%s%s%s", path, path[0] ? "." : "", key);
}

/* Checks that obj (an object) holds only keys from `allowed` (NULL-ended),
 * each at most once. O(members * allowed). */
static int check_keys(ctx *c, const cJSON *obj, const char *path, const char *const *allowed)
{
    unsigned seen = 0;
    for (const cJSON *it = obj->child; it; it = it->next) {
        int k = 0;
        while (allowed[k] && strcmp(allowed[k], it->string))
            k++;
        char f[128];
        join(f, sizeof f, path, it->string);
        if (!allowed[k]) {
            char list[256] = "";
            for (int i = 0; allowed[i]; i++) {
                size_t n = strlen(list);
                snprintf(list + n, sizeof list - n, "%s%s", i ? ", " : "", allowed[i]);
            }
            return fail(c, "unknown_field", f, "unknown field '%s' (allowed here: %s)", f, list);
        }
        if (seen & (1u << k))
            return fail(c, "duplicate_field", f, "field '%s' appears more than once", f);
        seen |= 1u << k;
    }
    return 0;
}

/* Member lookup: NULL when absent or null. */
static const cJSON *member(const cJSON *obj, const char *key)
{
    const cJSON *v = obj ? cJSON_GetObjectItemCaseSensitive(obj, key) : NULL;
    return v && !cJSON_IsNull(v) ? v : NULL;
}

/* Looks up member `key` of obj (absent or null: *out = NULL, 0). A present
 * member must pass is(), else the error says the field `must be <want>`.
 * f receives the field's full name for later messages. */
static int member_typed(ctx *c, const cJSON *obj, const char *key, const char *path,
                        cJSON_bool (*is)(const cJSON *), const char *want, char f[128],
                        const cJSON **out, int *present)
{
    const cJSON *v = member(obj, key);
    *out = NULL;
    if (present)
        *present = v != NULL;
    if (!v)
        return 0;
    join(f, 128, path, key);
    if (!is(v))
        return fail(c, "invalid_type", f, "'%s' must be %s", f, want);
    *out = v;
    return 0;
}

static int get_object(ctx *c, const cJSON *obj, const char *key, const char *path,
                      const cJSON **out)
{
    char f[128];
    return member_typed(c, obj, key, path, cJSON_IsObject, "an object", f, out, NULL);
}
static int get_str(ctx *c, const cJSON *obj, const char *key, const char *path,
                   const char **out)
{
    char f[128];
    const cJSON *v;
    *out = NULL;
    if (member_typed(c, obj, key, path, cJSON_IsString, "a string", f, &v, NULL))
        return -1;
    if (v)
        *out = v->valuestring;
    return 0;
}

static void clamp_note(ctx *c, const char *field)
{
    cJSON_AddItemToArray(c->clamped, cJSON_CreateString(field));
}

/* The names allowed in object `obj` (PARAM_NONE: the top level, which also
 * takes mesh_id), NULL-ended, in table order. */
static void allowed_keys(param_id obj, const char *keys[PARAM_COUNT + 2])
{
    int n = 0;
    if (obj == PARAM_NONE)
        keys[n++] = "mesh_id";
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        if (param_parent(d) == obj)
            keys[n++] = param_name(d);
    }
    keys[n] = NULL;
}

/* The server's limit on a row beyond the table's: the image side cap. */
static double row_hi(const ctx *c, const param_def *d)
{
    if (d->id == PARAM_WIDTH || d->id == PARAM_HEIGHT)
        return c->lim->max_image_side < d->hi ? c->lim->max_image_side : d->hi;
    return d->hi;
}

/* One leaf row of object obj (at path `path`) into p; *given set when present. */
static int parse_row(ctx *c, const cJSON *obj, const char *path, const param_def *d,
                     job_params *p, int *given)
{
    const char *key = param_name(d);
    char f[128];
    const cJSON *v;
    double x;
    switch (d->type) {
    case PT_UINT: {
        double hi = row_hi(c, d);
        if (member_typed(c, obj, key, path, cJSON_IsNumber, "an integer", f, &v, given))
            return -1;
        if (!v)
            return 0;
        x = v->valuedouble;
        if (!isfinite(x) || x != floor(x))
            return fail(c, "invalid_type", f, "'%s' must be an integer", f);
        if (x < d->lo || x > hi)
            return fail(c, "out_of_range", f, "'%s' must be an integer in [%.0f, %.0f], got %g",
                        f, d->lo, hi, x);
        param_set_uint(p, d, (uint64_t)x);
        return 0;
    }
    case PT_NUM:
        if (member_typed(c, obj, key, path, cJSON_IsNumber, "a number", f, &v, given))
            return -1;
        if (!v)
            return 0;
        x = v->valuedouble;
        if (!isfinite(x))
            return fail(c, "out_of_range", f, "'%s' must be a finite number", f);
        if (!param_in_range(d, x)) {
            char range[64];
            param_range_text(d, range, sizeof range);
            return fail(c, "out_of_range", f, "'%s' must be in %s, got %g", f, range, x);
        }
        param_set_num(p, d, x);
        return 0;
    case PT_BOOL:
        if (member_typed(c, obj, key, path, cJSON_IsBool, "true or false", f, &v, given))
            return -1;
        if (v)
            param_set_int(p, d, cJSON_IsTrue(v));
        return 0;
    case PT_ENUM: {
        if (member_typed(c, obj, key, path, cJSON_IsString, "a string", f, &v, given))
            return -1;
        if (!v)
            return 0;
        int e = param_enum_parse(d, v->valuestring, 0); /* the API is case-sensitive */
        if (e < 0) {
            char names[256];
            param_enum_list(d, ", ", names, sizeof names);
            return fail(c, "invalid_value", f, "unknown %s '%.40s' (%s)", f, v->valuestring,
                        names);
        }
        param_set_int(p, d, e);
        return 0;
    }
    case PT_VEC3: {
        double out[3];
        if (member_typed(c, obj, key, path, cJSON_IsArray, "an array of 3 numbers", f, &v, given))
            return -1;
        if (!v)
            return 0;
        if (cJSON_GetArraySize(v) != 3)
            return fail(c, "invalid_type", f, "'%s' must be an array of 3 numbers", f);
        int k = 0;
        for (const cJSON *it = v->child; it; it = it->next, k++) {
            if (!cJSON_IsNumber(it))
                return fail(c, "invalid_type", f, "'%s' must be an array of 3 numbers", f);
            if (!param_in_range(d, it->valuedouble)) {
                char hi[32], *e;
                snprintf(hi, sizeof hi, "%g", d->hi);
                if ((e = strstr(hi, "e+"))) /* 1e18, not 1e+18 */
                    memmove(e + 1, e + 2, strlen(e + 2) + 1);
                return fail(c, "out_of_range", f, "'%s' coordinates must be finite, |x| <= %s", f,
                            hi);
            }
            out[k] = it->valuedouble;
        }
        param_set_vec3(p, d, out);
        return 0;
    }
    default:
        return 0;
    }
}

/* Object `id` (PARAM_NONE: the request itself) at `path`: its keys, then its
 * rows in table order, nested objects recursively. */
static int parse_object(ctx *c, const cJSON *obj, param_id id, const char *path, job_params *p,
                        uint64_t *given)
{
    const char *keys[PARAM_COUNT + 2];
    allowed_keys(id, keys);
    if (check_keys(c, obj, path, keys))
        return -1;
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        if (param_parent(d) != id)
            continue;
        if (d->type == PT_OBJECT) {
            const cJSON *o;
            if (get_object(c, obj, param_name(d), path, &o))
                return -1;
            if (!o)
                continue;
            *given |= PARAM_BIT(i); /* sets its presence flag (render) */
            if (parse_object(c, o, d->id, d->path, p, given))
                return -1;
            continue;
        }
        int g = 0;
        if (parse_row(c, obj, path, d, p, &g))
            return -1;
        if (g)
            *given |= PARAM_BIT(i);
    }
    return 0;
}

static cJSON *effective_json(const jp_result *r)
{
    membuf b = {0};
    json_out j;
    json_init(&j, membuf_write_fn, &b, 0);
    json_obj_begin(&j);
    if (r->mesh_id[0])
        json_key(&j, "mesh_id"), json_str(&j, r->mesh_id);
    job_params_write_members(&j, &r->p, 0);
    json_obj_end(&j);
    cJSON *o = json_finish(&j) ? NULL : cJSON_ParseWithLength(membuf_text(&b), b.len);
    membuf_free(&b);
    return o;
}

static int from_json(const cJSON *root, const srv_limits *lim, int need_mesh_id, jp_result *out,
                     jp_error *e)
{
    memset(out, 0, sizeof *out);
    memset(e, 0, sizeof *e);
    e->position = -1;
    job_params_default(&out->p);
    job_params *p = &out->p;
    ctx c = {e, lim, cJSON_CreateArray()};
    out->clamped = c.clamped;
    if (!c.clamped)
        return fail(&c, "internal", "", "out of memory");
    if (!cJSON_IsObject(root))
        return fail(&c, "invalid_type", "", "the job parameters must be a JSON object");

    uint64_t given = 0;
    const char *s;
    const char *keys[PARAM_COUNT + 2];
    allowed_keys(PARAM_NONE, keys);
    if (check_keys(&c, root, "", keys) || get_str(&c, root, "mesh_id", "", &s))
        return -1;
    if (s && !need_mesh_id)
        return fail(&c, "unknown_field", "mesh_id",
                    "'mesh_id' must not be given when the request carries a mesh part");
    if (!s && need_mesh_id)
        return fail(&c, "missing_field", "mesh_id", "'mesh_id' is required");
    if (s) {
        if (!util_id_valid('m', s))
            return fail(&c, "invalid_value", "mesh_id", "'mesh_id' is not a mesh id");
        memcpy(out->mesh_id, s, ID_BUF);
    }
    if (parse_object(&c, root, PARAM_NONE, "", p, &given))
        return -1;
    param_apply_given(p, given);
    if (p->render) {
        double side = row_hi(&c, param_get(PARAM_WIDTH));
        if (p->rp.width > side || p->rp.height > side)
            return fail(&c, "out_of_range", p->rp.width > side ? "render.width" : "render.height",
                        "render size %ux%u exceeds the server cap of %.0f per side",
                        p->rp.width, p->rp.height, side);
    }

    /* Server caps: budgets are lowered to the cap and reported. */
    if (lim->max_time_limit_s > 0 &&
        (p->opt.time_limit_s == 0 || p->opt.time_limit_s > lim->max_time_limit_s)) {
        if (given & PARAM_BIT(PARAM_TIME_LIMIT_S))
            clamp_note(&c, "termination.time_limit_s");
        p->opt.time_limit_s = lim->max_time_limit_s;
    }
    if (lim->max_iterations > 0 &&
        (p->opt.max_iterations == 0 || p->opt.max_iterations > lim->max_iterations)) {
        if ((given & PARAM_BIT(PARAM_MAX_ITERATIONS)) ||
            p->opt.max_iterations > lim->max_iterations)
            clamp_note(&c, "termination.max_iterations");
        p->opt.max_iterations = lim->max_iterations;
    }
    if (lim->max_threads > 0 && p->opt.threads > lim->max_threads) {
        if (given & PARAM_BIT(PARAM_THREADS))
            clamp_note(&c, "threads");
        p->opt.threads = lim->max_threads;
    }

    char err[256];
    int bad = job_params_check(p, err, sizeof err);
    if (bad)
        return fail(&c, "invalid_value", param_get((param_id)bad)->path, "%s", err);

    out->effective = effective_json(out);
    if (!out->effective)
        return fail(&c, "internal", "", "out of memory");
    return 0;
}

int jp_from_json(const cJSON *root, const srv_limits *lim, int need_mesh_id, jp_result *out,
                 jp_error *e)
{
    int rc = from_json(root, lim, need_mesh_id, out, e);
    if (rc)
        jp_free(out);
    return rc;
}

int jp_parse(const char *text, size_t len, const srv_limits *lim, int need_mesh_id,
             jp_result *out, jp_error *e)
{
    memset(out, 0, sizeof *out);
    memset(e, 0, sizeof *e);
    cJSON *root = json_parse_body(text, len, e);
    if (!root)
        return -1;
    int rc = jp_from_json(root, lim, need_mesh_id, out, e);
    cJSON_Delete(root);
    return rc;
}

void jp_free(jp_result *r)
{
    cJSON_Delete(r->effective);
    cJSON_Delete(r->clamped);
    r->effective = r->clamped = NULL;
}

cJSON *jp_limits_json(const srv_limits *lim)
{
    cJSON *o = cJSON_CreateObject();
    if (!o)
        return NULL;
    cJSON_AddNumberToObject(o, "max_time_limit_s", lim->max_time_limit_s);
    cJSON_AddNumberToObject(o, "max_iterations", (double)lim->max_iterations);
    cJSON_AddNumberToObject(o, "max_image_side", lim->max_image_side);
    cJSON_AddNumberToObject(o, "max_threads", lim->max_threads);
    cJSON_AddNumberToObject(o, "max_triangles", (double)lim->max_triangles);
    cJSON_AddNumberToObject(o, "max_upload_bytes", (double)lim->max_upload_bytes);
    cJSON_AddNumberToObject(o, "max_queue", lim->max_queue);
    cJSON_AddNumberToObject(o, "max_batch_jobs", lim->max_batch_jobs);
    return o;
}
