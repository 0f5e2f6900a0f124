/* job_params.c - strict JSON -> job_params with server caps, and the
 * effective parameters back to JSON (see job_params.h). */
#include "job_params.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "json_util.h"

#define MAX_SEED 9007199254740991.0 /* 2^53 - 1: every integer below is exact in JSON */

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

static int fail(ctx *c, const char *code, const char *field, const char *fmt, ...)
{
    jp_error *e = c->e;
    e->status = 422;
    snprintf(e->code, sizeof e->code, "%s", code);
    snprintf(e->field, sizeof e->field, "%s", field);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(e->msg, sizeof e->msg, fmt, ap);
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

/* A finite number in [lo, hi] (lo exclusive when lo_open). *present = 0
 * when absent (out untouched). */
static int get_num(ctx *c, const cJSON *obj, const char *key, const char *path, double lo,
                   int lo_open, double hi, int hi_open, double *out, int *present)
{
    char f[128];
    const cJSON *v;
    if (member_typed(c, obj, key, path, cJSON_IsNumber, "a number", f, &v, present))
        return -1;
    if (!v)
        return 0;
    double x = v->valuedouble;
    if (!isfinite(x))
        return fail(c, "out_of_range", f, "'%s' must be a finite number", f);
    if (x < lo || (lo_open && x == lo) || x > hi || (hi_open && x == hi))
        return fail(c, "out_of_range", f, "'%s' must be in %c%g, %g%c, got %g", f,
                    lo_open ? '(' : '[', lo, hi, hi_open ? ')' : ']', x);
    *out = x;
    return 0;
}
static int get_uint(ctx *c, const cJSON *obj, const char *key, const char *path, double lo,
                    double hi, uint64_t *out, int *present)
{
    char f[128];
    const cJSON *v;
    if (member_typed(c, obj, key, path, cJSON_IsNumber, "an integer", f, &v, present))
        return -1;
    if (!v)
        return 0;
    double x = v->valuedouble;
    if (!isfinite(x) || x != floor(x))
        return fail(c, "invalid_type", f, "'%s' must be an integer", f);
    if (x < lo || x > hi)
        return fail(c, "out_of_range", f, "'%s' must be an integer in [%.0f, %.0f], got %g", f,
                    lo, hi, x);
    *out = (uint64_t)x;
    return 0;
}

static int get_u32(ctx *c, const cJSON *obj, const char *key, const char *path, double lo,
                   double hi, uint32_t *out, int *present)
{
    uint64_t u;
    int pr = 0;
    if (get_uint(c, obj, key, path, lo, hi, &u, &pr))
        return -1;
    if (pr)
        *out = (uint32_t)u;
    if (present)
        *present = pr;
    return 0;
}

static int get_bool(ctx *c, const cJSON *obj, const char *key, const char *path, int *out,
                    int *present)
{
    char f[128];
    const cJSON *v;
    if (member_typed(c, obj, key, path, cJSON_IsBool, "true or false", f, &v, present))
        return -1;
    if (!v)
        return 0;
    *out = cJSON_IsTrue(v);
    return 0;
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

static int get_vec3(ctx *c, const cJSON *obj, const char *key, const char *path, double out[3],
                    int *present)
{
    char f[128];
    const cJSON *v;
    if (member_typed(c, obj, key, path, cJSON_IsArray, "an array of 3 numbers", f, &v, present))
        return -1;
    if (!v)
        return 0;
    if (cJSON_GetArraySize(v) != 3)
        return fail(c, "invalid_type", f, "'%s' must be an array of 3 numbers", f);
    int k = 0;
    for (const cJSON *it = v->child; it; it = it->next, k++) {
        if (!cJSON_IsNumber(it))
            return fail(c, "invalid_type", f, "'%s' must be an array of 3 numbers", f);
        if (!isfinite(it->valuedouble) || fabs(it->valuedouble) > 1e18)
            return fail(c, "out_of_range", f, "'%s' coordinates must be finite, |x| <= 1e18", f);
        out[k] = it->valuedouble;
    }
    return 0;
}

static void clamp_note(ctx *c, const char *field)
{
    cJSON_AddItemToArray(c->clamped, cJSON_CreateString(field));
}

static const char *const TOP_KEYS[] = {"mesh_id",     "builder", "leaf_size", "optimizer",
                                       "termination", "cost_model", "collapse", "collapse_leaf",
                                       "render",      "seed",    "threads",   NULL};
static const char *const OPT_KEYS[] = {"method", "selection", "batch", NULL};
static const char *const TERM_KEYS[] = {"max_iterations", "time_limit_s", "target_cost",
                                        "converge", NULL};
static const char *const CONV_KEYS[] = {"window", "epsilon", NULL};
static const char *const COST_KEYS[] = {"ct", "ci", NULL};
static const char *const RENDER_KEYS[] = {"width", "height", "shadows", "repeats", "eye",
                                          "target", "up", "fov", "light", "image", "heatmap",
                                          "tracer", NULL};

static int parse_optimizer(ctx *c, const cJSON *root, job_params *p)
{
    const cJSON *o;
    if (get_object(c, root, "optimizer", "", &o))
        return -1;
    if (!o)
        return 0;
    if (check_keys(c, o, "optimizer", OPT_KEYS))
        return -1;
    const char *s;
    if (get_str(c, o, "method", "optimizer", &s))
        return -1;
    if (s && opt_method_parse(s, &p->opt.method))
        return fail(c, "invalid_value", "optimizer.method",
                    "unknown optimizer.method '%.40s' (none, insertion, rotation, annealing)", s);
    if (get_str(c, o, "selection", "optimizer", &s))
        return -1;
    if (s && opt_selection_parse(s, &p->opt.selection))
        return fail(c, "invalid_value", "optimizer.selection",
                    "unknown optimizer.selection '%.40s' (comb, area, sum, min, random)", s);
    return get_num(c, o, "batch", "optimizer", 1e-6, 0, 1.0, 0, &p->opt.batch, NULL);
}

static int parse_termination(ctx *c, const cJSON *root, job_params *p, int *iters_given,
                             int *time_given)
{
    const cJSON *t, *cv;
    *iters_given = *time_given = 0;
    if (get_object(c, root, "termination", "", &t))
        return -1;
    if (!t)
        return 0;
    if (check_keys(c, t, "termination", TERM_KEYS) ||
        get_uint(c, t, "max_iterations", "termination", 0, 1e9, &p->opt.max_iterations,
                 iters_given) ||
        get_num(c, t, "time_limit_s", "termination", 0, 0, 1e7, 0, &p->opt.time_limit_s,
                time_given) ||
        get_num(c, t, "target_cost", "termination", 0, 0, 1e30, 0, &p->opt.target_cost, NULL) ||
        get_object(c, t, "converge", "termination", &cv))
        return -1;
    if (!cv)
        return 0;
    return check_keys(c, cv, "termination.converge", CONV_KEYS) ||
                   get_u32(c, cv, "window", "termination.converge", 1, 1e6, &p->opt.window,
                           NULL) ||
                   get_num(c, cv, "epsilon", "termination.converge", 0, 0, 1, 1,
                           &p->opt.epsilon, NULL)
               ? -1
               : 0;
}

static int parse_render(ctx *c, const cJSON *root, jp_result *out)
{
    job_params *p = &out->p;
    const cJSON *r;
    if (get_object(c, root, "render", "", &r))
        return -1;
    if (!r)
        return 0;
    p->render = 1;
    out->want_image = 1;
    if (check_keys(c, r, "render", RENDER_KEYS))
        return -1;
    double side = c->lim->max_image_side < 16384 ? c->lim->max_image_side : 16384;
    int pe = 0, pt = 0, pu = 0, pl = 0;
    if (get_u32(c, r, "width", "render", 1, side, &p->rp.width, NULL) ||
        get_u32(c, r, "height", "render", 1, side, &p->rp.height, NULL) ||
        get_bool(c, r, "shadows", "render", &p->rp.shadows, NULL) ||
        get_u32(c, r, "repeats", "render", 1, 100, &p->rp.repeats, NULL) ||
        get_vec3(c, r, "eye", "render", p->rp.eye, &pe) ||
        get_vec3(c, r, "target", "render", p->rp.target, &pt) ||
        get_vec3(c, r, "up", "render", p->rp.up, &pu) ||
        get_num(c, r, "fov", "render", 1, 0, 179, 0, &p->rp.fov_deg, NULL) ||
        get_vec3(c, r, "light", "render", p->rp.light, &pl) ||
        get_bool(c, r, "image", "render", &out->want_image, NULL) ||
        get_bool(c, r, "heatmap", "render", &out->want_heatmap, NULL))
        return -1;
    const char *tr;
    if (get_str(c, r, "tracer", "render", &tr))
        return -1;
    if (tr && render_tracer_parse(tr, &p->rp.tracer))
        return fail(c, "invalid_value", "render.tracer",
                    "unknown render.tracer '%.40s' (fast, binary)", tr);
    if (pe || pt || pu)
        p->rp.has_camera = 1;
    if (pl)
        p->rp.has_light = 1;
    if (p->rp.width > side || p->rp.height > side)
        return fail(c, "out_of_range", p->rp.width > side ? "render.width" : "render.height",
                    "render size %ux%u exceeds the server cap of %.0f per side",
                    p->rp.width, p->rp.height, side);
    return 0;
}

/* Finds which field a core check message is about (they start with or
 * mention the parameter). */
static const char *field_of_message(const char *msg)
{
    static const struct {
        const char *needle, *field;
    } MAP[] = {{"cost_model.ct", "cost_model.ct"},
               {"cost_model.ci", "cost_model.ci"},
               {"cost model", "cost_model"},
               {"leaf_size", "leaf_size"},
               {"collapse", "collapse_leaf"},
               {"render", "render"},
               {"batch", "optimizer.batch"},
               {"selection", "optimizer.selection"},
               {"optimizer", "optimizer.method"},
               {"time_limit", "termination.time_limit_s"},
               {"target_cost", "termination.target_cost"},
               {"epsilon", "termination.converge.epsilon"},
               {"window", "termination.converge.window"}};
    for (size_t i = 0; i < sizeof MAP / sizeof MAP[0]; i++)
        if (strstr(msg, MAP[i].needle))
            return MAP[i].field;
    return "";
}

static cJSON *vec3_json(const double v[3])
{
    return cJSON_CreateDoubleArray(v, 3);
}

static cJSON *effective_json(const jp_result *r)
{
    const job_params *p = &r->p;
    cJSON *o = cJSON_CreateObject(), *x;
    if (!o)
        return NULL;
    if (r->mesh_id[0])
        cJSON_AddStringToObject(o, "mesh_id", r->mesh_id);
    cJSON_AddStringToObject(o, "builder", bvh_builder_name(p->build.builder));
    cJSON_AddNumberToObject(o, "leaf_size", p->build.max_leaf);
    x = cJSON_AddObjectToObject(o, "optimizer");
    cJSON_AddStringToObject(x, "method", opt_method_name(p->opt.method));
    cJSON_AddStringToObject(x, "selection", opt_selection_name(p->opt.selection));
    cJSON_AddNumberToObject(x, "batch", p->opt.batch);
    x = cJSON_AddObjectToObject(o, "termination");
    cJSON_AddNumberToObject(x, "max_iterations", (double)p->opt.max_iterations);
    cJSON_AddNumberToObject(x, "time_limit_s", p->opt.time_limit_s);
    cJSON_AddNumberToObject(x, "target_cost", p->opt.target_cost);
    cJSON *cv = cJSON_AddObjectToObject(x, "converge");
    cJSON_AddNumberToObject(cv, "window", p->opt.window);
    cJSON_AddNumberToObject(cv, "epsilon", p->opt.epsilon);
    x = cJSON_AddObjectToObject(o, "cost_model");
    cJSON_AddNumberToObject(x, "ct", p->build.cost.ct);
    cJSON_AddNumberToObject(x, "ci", p->build.cost.ci);
    cJSON_AddBoolToObject(o, "collapse", p->collapse);
    cJSON_AddNumberToObject(o, "collapse_leaf", p->collapse_leaf);
    if (p->render) {
        x = cJSON_AddObjectToObject(o, "render");
        cJSON_AddNumberToObject(x, "width", p->rp.width);
        cJSON_AddNumberToObject(x, "height", p->rp.height);
        cJSON_AddBoolToObject(x, "shadows", p->rp.shadows);
        cJSON_AddStringToObject(x, "tracer", render_tracer_name(p->rp.tracer));
        cJSON_AddNumberToObject(x, "repeats", p->rp.repeats);
        cJSON_AddNumberToObject(x, "fov", p->rp.fov_deg);
        if (p->rp.has_camera) {
            cJSON_AddItemToObject(x, "eye", vec3_json(p->rp.eye));
            cJSON_AddItemToObject(x, "target", vec3_json(p->rp.target));
            cJSON_AddItemToObject(x, "up", vec3_json(p->rp.up));
        }
        if (p->rp.has_light)
            cJSON_AddItemToObject(x, "light", vec3_json(p->rp.light));
        cJSON_AddBoolToObject(x, "image", r->want_image);
        cJSON_AddBoolToObject(x, "heatmap", r->want_heatmap);
    } else {
        cJSON_AddNullToObject(o, "render");
    }
    cJSON_AddNumberToObject(o, "seed", (double)p->opt.seed);
    cJSON_AddNumberToObject(o, "threads", p->opt.threads);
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
    if (check_keys(&c, root, "", TOP_KEYS))
        return -1;

    const char *s;
    if (get_str(&c, root, "mesh_id", "", &s))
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
    if (get_str(&c, root, "builder", "", &s))
        return -1;
    if (s && bvh_builder_parse(s, &p->build.builder))
        return fail(&c, "invalid_value", "builder",
                    "unknown builder '%.40s' (median, sah_binned, sah_sweep)", s);
    if (get_u32(&c, root, "leaf_size", "", 1, 255, &p->build.max_leaf, NULL))
        return -1;
    if (parse_optimizer(&c, root, p))
        return -1;
    int iters_given, time_given;
    if (parse_termination(&c, root, p, &iters_given, &time_given))
        return -1;

    const cJSON *cm;
    if (get_object(&c, root, "cost_model", "", &cm))
        return -1;
    if (cm && (check_keys(&c, cm, "cost_model", COST_KEYS) ||
               get_num(&c, cm, "ct", "cost_model", 1e-6, 0, 1e6, 0, &p->build.cost.ct, NULL) ||
               get_num(&c, cm, "ci", "cost_model", 1e-6, 0, 1e6, 0, &p->build.cost.ci, NULL)))
        return -1;
    p->opt.cost = p->build.cost;

    int leaf_given = 0;
    if (get_bool(&c, root, "collapse", "", &p->collapse, NULL) ||
        get_u32(&c, root, "collapse_leaf", "", 1, 255, &p->collapse_leaf, &leaf_given))
        return -1;
    if (leaf_given && !member(root, "collapse"))
        p->collapse = 1; /* as the CLI: --collapse-leaf implies --collapse */

    if (parse_render(&c, root, out))
        return -1;
    p->want_image = p->render && out->want_image;
    p->want_heatmap = p->render && out->want_heatmap;

    if (get_uint(&c, root, "seed", "", 0, MAX_SEED, &p->opt.seed, NULL))
        return -1;
    int threads_given = 0;
    if (get_u32(&c, root, "threads", "", 1, 256, &p->opt.threads, &threads_given))
        return -1;

    /* Server caps: budgets are lowered to the cap and reported. */
    if (lim->max_time_limit_s > 0 &&
        (p->opt.time_limit_s == 0 || p->opt.time_limit_s > lim->max_time_limit_s)) {
        if (time_given)
            clamp_note(&c, "termination.time_limit_s");
        p->opt.time_limit_s = lim->max_time_limit_s;
    }
    if (lim->max_iterations > 0 &&
        (p->opt.max_iterations == 0 || p->opt.max_iterations > lim->max_iterations)) {
        if (iters_given || p->opt.max_iterations > lim->max_iterations)
            clamp_note(&c, "termination.max_iterations");
        p->opt.max_iterations = lim->max_iterations;
    }
    if (lim->max_threads > 0 && p->opt.threads > lim->max_threads) {
        if (threads_given)
            clamp_note(&c, "threads");
        p->opt.threads = lim->max_threads;
    }
    p->rp.threads = p->opt.threads;

    char err[256];
    opt_params op = p->opt;
    if (job_params_check(p, err, sizeof err) || opt_params_check(&op, err, sizeof err))
        return fail(&c, "invalid_value", field_of_message(err), "%s", err);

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
    size_t pos;
    int line, col;
    cJSON *root = json_parse(text, len, &pos, &line, &col);
    if (!root) {
        e->status = 400;
        snprintf(e->code, sizeof e->code, "invalid_json");
        e->position = (long)pos;
        e->line = line;
        e->col = col;
        snprintf(e->msg, sizeof e->msg, "malformed JSON at byte %zu (line %d, column %d)", pos,
                 line, col);
        return -1;
    }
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
    return o;
}
