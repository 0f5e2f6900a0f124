/* params.c - the parameter table expanded into param_def rows, field access
 * by row, the defaults and checks of job_params, and the JSON writer. */
#include "params.h"

#include <math.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include "err.h"

/* Enum adapters: the names stay in their modules (build.c, optimize.c, render.c). */
static const char *en_builder(int v)
{
    return bvh_builder_name((bvh_builder)v);
}
static const char *en_method(int v)
{
    return opt_method_name((opt_method)v);
}
static const char *en_selection(int v)
{
    return opt_selection_name((opt_selection)v);
}
static const char *en_tracer(int v)
{
    return render_tracer_name((render_tracer)v);
}

#define FIELD_SIZE(f) sizeof(((job_params *)0)->f)
#define SET(f) ((long)offsetof(job_params, f))
#define NOSET (-1L)
/* A field's size must fit its type; checked at compile time for every row. */
#define SIZE_FITS(t, f)                                                                     \
    ((t) == PT_UINT ? FIELD_SIZE(f) == 4 || FIELD_SIZE(f) == 8                              \
     : (t) == PT_NUM ? FIELD_SIZE(f) == sizeof(double)                                      \
     : (t) == PT_VEC3 ? FIELD_SIZE(f) == 3 * sizeof(double)                                 \
                      : FIELD_SIZE(f) == sizeof(int))

#define ROW_P(id, path, type, field, lo, hi, def, flags, sets, names, cli, meta, help)      \
    [PARAM_##id] = {PARAM_##id, path, type, offsetof(job_params, field), FIELD_SIZE(field), \
                    lo, hi, def, flags, sets, names, cli, meta, help},
#define ROW_O(id, path, sets) \
    [PARAM_##id] = {PARAM_##id, path, PT_OBJECT, 0, 0, 0, 0, 0, 0, sets, NULL, NULL, NULL, NULL},
static const param_def ROWS[PARAM_COUNT] = {JOB_PARAM_TABLE(ROW_P, ROW_O)};

#define CHECK_P(id, path, type, field, ...) \
    _Static_assert(SIZE_FITS(type, field), "field type of " path);
#define CHECK_O(...)
JOB_PARAM_TABLE(CHECK_P, CHECK_O)
_Static_assert(PARAM_COUNT <= 64, "given-masks are 64 bits");

const param_def *param_get(param_id id)
{
    return id > PARAM_NONE && id < PARAM_COUNT ? &ROWS[id] : NULL;
}

const char *param_name(const param_def *d)
{
    const char *dot = strrchr(d->path, '.');
    return dot ? dot + 1 : d->path;
}

param_id param_parent(const param_def *d)
{
    size_t n = (size_t)(param_name(d) - d->path);
    if (n == 0)
        return PARAM_NONE;
    for (int i = d->id - 1; i > PARAM_NONE; i--)
        if (ROWS[i].type == PT_OBJECT && strlen(ROWS[i].path) == n - 1 &&
            !strncmp(ROWS[i].path, d->path, n - 1))
            return (param_id)i;
    return PARAM_NONE;
}

param_id param_find(const char *path)
{
    for (int i = PARAM_NONE + 1; path && i < PARAM_COUNT; i++)
        if (!strcmp(ROWS[i].path, path))
            return (param_id)i;
    return PARAM_NONE;
}

int param_in_range(const param_def *d, double x)
{
    if (!isfinite(x) || x < d->lo || x > d->hi)
        return 0;
    if (((d->flags & PF_LO_OPEN) && x == d->lo) || ((d->flags & PF_HI_OPEN) && x == d->hi))
        return 0;
    return d->type == PT_NUM || d->type == PT_VEC3 || x == floor(x);
}

void param_range_text(const param_def *d, char *buf, size_t len)
{
    snprintf(buf, len, d->type == PT_UINT ? "%c%.0f, %.0f%c" : "%c%g, %g%c",
             d->flags & PF_LO_OPEN ? '(' : '[', d->lo, d->hi, d->flags & PF_HI_OPEN ? ')' : ']');
}

int param_enum_parse(const param_def *d, const char *s, int any_case)
{
    for (int v = 0; s && d->names && v <= (int)d->hi; v++)
        if (any_case ? !strcasecmp(s, d->names(v)) : !strcmp(s, d->names(v)))
            return v;
    return -1;
}

void param_enum_list(const param_def *d, const char *sep, char *buf, size_t len)
{
    size_t n = 0;
    buf[0] = 0;
    for (int v = 0; d->names && v <= (int)d->hi && n < len; v++) {
        int k = snprintf(buf + n, len - n, "%s%s", v ? sep : "", d->names(v));
        if (k < 0)
            break;
        n += (size_t)k;
    }
}

static void *field(job_params *p, const param_def *d)
{
    return (char *)p + d->offset;
}
static const void *cfield(const job_params *p, const param_def *d)
{
    return (const char *)p + d->offset;
}

uint64_t param_get_uint(const job_params *p, const param_def *d)
{
    if (d->size == 8) {
        uint64_t v;
        memcpy(&v, cfield(p, d), 8);
        return v;
    }
    uint32_t v;
    memcpy(&v, cfield(p, d), 4);
    return v;
}

int param_get_int(const job_params *p, const param_def *d)
{
    int v;
    memcpy(&v, cfield(p, d), sizeof v);
    return v;
}

double param_get_num(const job_params *p, const param_def *d)
{
    double v;
    switch (d->type) {
    case PT_UINT:
        return (double)param_get_uint(p, d);
    case PT_NUM:
        memcpy(&v, cfield(p, d), sizeof v);
        return v;
    case PT_BOOL:
    case PT_ENUM:
        return param_get_int(p, d);
    default:
        return 0;
    }
}

const double *param_get_vec3(const job_params *p, const param_def *d)
{
    return (const double *)cfield(p, d);
}

void param_set_uint(job_params *p, const param_def *d, uint64_t v)
{
    if (d->size == 8) {
        memcpy(field(p, d), &v, 8);
    } else {
        uint32_t u = (uint32_t)v;
        memcpy(field(p, d), &u, 4);
    }
}

void param_set_num(job_params *p, const param_def *d, double v)
{
    if (d->type == PT_UINT)
        param_set_uint(p, d, (uint64_t)v);
    else if (d->type == PT_NUM)
        memcpy(field(p, d), &v, sizeof v);
    else if (d->type == PT_BOOL || d->type == PT_ENUM)
        param_set_int(p, d, (int)v);
}

void param_set_int(job_params *p, const param_def *d, int v)
{
    memcpy(field(p, d), &v, sizeof v);
}

void param_set_vec3(job_params *p, const param_def *d, const double v[3])
{
    memcpy(field(p, d), v, 3 * sizeof(double));
}

void param_apply_given(job_params *p, uint64_t given)
{
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = &ROWS[i];
        if (!(given & PARAM_BIT(i)) || d->sets < 0)
            continue; /* objects too: a present object sets its presence flag */
        int self_given = 0; /* the flag is itself a parameter given in the same request */
        for (int k = PARAM_NONE + 1; k < PARAM_COUNT; k++)
            if (ROWS[k].type != PT_OBJECT && (long)ROWS[k].offset == d->sets &&
                (given & PARAM_BIT(k)))
                self_given = 1;
        if (!self_given) {
            int one = 1;
            memcpy((char *)p + d->sets, &one, sizeof one);
        }
    }
}

void job_params_default(job_params *p)
{
    memset(p, 0, sizeof *p);
    bvh_build_opts_default(&p->build);
    opt_params_default(&p->opt);
    render_params_default(&p->rp);
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = &ROWS[i];
        if (d->type != PT_OBJECT && d->type != PT_VEC3)
            param_set_num(p, d, d->def);
    }
}

int job_params_check(const job_params *p, char *err, size_t errlen)
{
    char range[64];
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = &ROWS[i];
        int ok = 1;
        if (d->type == PT_VEC3) {
            const double *v = param_get_vec3(p, d);
            ok = param_in_range(d, v[0]) && param_in_range(d, v[1]) && param_in_range(d, v[2]);
        } else if (d->type != PT_OBJECT && d->type != PT_BOOL) {
            ok = param_in_range(d, param_get_num(p, d));
        }
        if (!ok) {
            param_range_text(d, range, sizeof range);
            bvh_seterr(err, errlen, BVH_EINVAL, "%s must be in %s", d->path, range);
            return i;
        }
    }
    if (p->opt.method == OPT_INSERTION && p->build.max_leaf != 1) {
        bvh_seterr(err, errlen, BVH_EINVAL,
                   "leaf_size must be 1 with the insertion optimizer "
                   "(use collapse to merge leaves afterwards)");
        return PARAM_LEAF_SIZE;
    }
    return PARAM_NONE;
}

static int under(const param_def *d, const param_def *obj)
{
    size_t n = strlen(obj->path);
    return !strncmp(d->path, obj->path, n) && d->path[n] == '.';
}

static int flag_on(const job_params *p, long off)
{
    int v;
    memcpy(&v, (const char *)p + off, sizeof v);
    return v != 0;
}

void job_params_write_members(json_out *j, const job_params *p, int request)
{
    const param_def *open[8];
    int depth = 0;
    const param_def *skip = NULL; /* an object written as null: its rows are left out */
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = &ROWS[i];
        while (depth > 0 && !under(d, open[depth - 1])) {
            json_obj_end(j);
            depth--;
        }
        if (skip && under(d, skip))
            continue;
        skip = NULL;
        if (d->type == PT_OBJECT) {
            json_key(j, param_name(d));
            if (d->sets >= 0 && !flag_on(p, d->sets)) {
                json_null(j);
                skip = d;
            } else if (depth < 8) {
                json_obj_begin(j);
                open[depth++] = d;
            }
            continue;
        }
        if (d->type == PT_VEC3 && d->sets >= 0 && !flag_on(p, d->sets))
            continue;
        if (request && (d->flags & PF_OMIT_ZERO) && param_get_num(p, d) == 0)
            continue;
        json_key(j, param_name(d));
        switch (d->type) {
        case PT_UINT:
            json_uint(j, param_get_uint(p, d));
            break;
        case PT_NUM:
            json_num(j, param_get_num(p, d));
            break;
        case PT_BOOL:
            json_bool(j, param_get_int(p, d));
            break;
        case PT_ENUM:
            json_str(j, d->names(param_get_int(p, d)));
            break;
        case PT_VEC3:
            json_arr_begin(j);
            for (int k = 0; k < 3; k++)
                json_num(j, param_get_vec3(p, d)[k]);
            json_arr_end(j);
            break;
        default:
            break;
        }
    }
    while (depth-- > 0)
        json_obj_end(j);
}
