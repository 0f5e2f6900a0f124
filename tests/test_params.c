/* test_params.c - the job parameter table (core/params_table.h): rows are
 * well formed, defaults are in range and agree with the modules' own
 * defaults, job_params_check names the offending row, the `sets` flags, and
 * the JSON writer's shape. (The table against the JSON Schema:
 * tests/server/test_params_schema.c.) */
#include <math.h>
#include <string.h>

#include "params.h"
#include "testlib.h"

static void t_rows_well_formed(void)
{
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        CHECKF(d && d->id == (param_id)i && d->path, "row %d", i);
        CHECKF(param_find(d->path) == (param_id)i, "%s: path not unique", d->path);
        param_id par = param_parent(d);
        CHECKF(strchr(d->path, '.') == NULL || par != PARAM_NONE, "%s: no enclosing object",
               d->path);
        CHECKF(par == PARAM_NONE || param_get(par)->type == PT_OBJECT, "%s", d->path);
        if (d->type == PT_OBJECT)
            continue;
        CHECKF(d->lo <= d->hi, "%s: empty range", d->path);
        CHECKF(d->help, "%s: no help", d->path);
        if (d->type == PT_ENUM) {
            CHECKF(d->names && d->lo == 0, "%s", d->path);
            for (int v = 0; v <= (int)d->hi; v++) {
                const char *n = d->names(v);
                CHECKF(n && param_enum_parse(d, n, 0) == v, "%s: value %d", d->path, v);
                char up[64];
                size_t k = 0;
                for (; n[k] && k + 1 < sizeof up; k++)
                    up[k] = (char)(n[k] >= 'a' && n[k] <= 'z' ? n[k] - 32 : n[k]);
                up[k] = 0;
                CHECKF(param_enum_parse(d, up, 1) == v, "%s: CLI any case", d->path);
                CHECKF(param_enum_parse(d, up, 0) == -1, "%s: API exact case", d->path);
            }
        }
        if (d->type != PT_VEC3)
            CHECKF(param_in_range(d, d->def), "%s: default %g out of range", d->path, d->def);
        /* rows sharing a CLI option are adjacent, the first says the separator */
        if (d->cli && i > 1 && param_get((param_id)(i - 1))->cli &&
            !strcmp(param_get((param_id)(i - 1))->cli, d->cli))
            CHECKF(PF_SEP_OF(param_get((param_id)(i - 1))->flags) ||
                       (i > 2 && PF_SEP_OF(param_get((param_id)(i - 2))->flags)),
                   "%s: shared option without separator", d->path);
    }
}

static int inside(const param_def *d, size_t base, size_t size)
{
    return d->offset - base < size; /* unsigned: below base wraps to large */
}

/* The table's defaults are the modules' own (bvh_build_opts_default,
 * opt_params_default, render_params_default), so core users that skip
 * job_params get the same job. */
static void t_defaults_agree_with_modules(void)
{
    job_params p, m;
    job_params_default(&p);
    memset(&m, 0, sizeof m);
    bvh_build_opts_default(&m.build);
    opt_params_default(&m.opt);
    render_params_default(&m.rp);
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        if (d->type == PT_OBJECT || d->type == PT_VEC3)
            continue;
        CHECKF(param_get_num(&p, d) == d->def, "%s: job_params_default %g, table %g", d->path,
               param_get_num(&p, d), d->def);
        /* fields outside the modules' structs (collapse, images) have no module default */
        if (inside(d, offsetof(job_params, build), sizeof m.build) ||
            inside(d, offsetof(job_params, opt), sizeof m.opt) ||
            inside(d, offsetof(job_params, rp), sizeof m.rp))
            CHECKF(param_get_num(&m, d) == d->def, "%s: module default %g, table %g", d->path,
                   param_get_num(&m, d), d->def);
    }
    CHECK(job_params_check(&p, NULL, 0) == PARAM_NONE);
}

/* Each row out of range is reported by its own id (the API's `field`). */
static void t_check_names_the_row(void)
{
    char err[256];
    for (int i = PARAM_NONE + 1; i < PARAM_COUNT; i++) {
        const param_def *d = param_get((param_id)i);
        if (d->type == PT_OBJECT || d->type == PT_BOOL)
            continue;
        job_params p;
        job_params_default(&p);
        if (d->type == PT_VEC3) {
            double v[3] = {0, NAN, 0};
            param_set_vec3(&p, d, v);
        } else if (d->type == PT_ENUM) {
            param_set_int(&p, d, (int)d->hi + 1);
        } else if (d->lo > 0 || (d->flags & PF_LO_OPEN)) {
            param_set_num(&p, d, d->type == PT_UINT ? d->lo - 1 : d->lo / 2);
        } else if (d->type == PT_NUM) {
            param_set_num(&p, d, -1);
        } else if (d->hi < 1e19) {
            param_set_uint(&p, d, (uint64_t)d->hi + 1);
        } else {
            continue;
        }
        int got = job_params_check(&p, err, sizeof err);
        CHECKF(got == i, "%s: check returned %d (%s)", d->path, got, err);
        CHECKF(strstr(err, d->path), "%s: message '%s'", d->path, err);
    }
    job_params p;
    job_params_default(&p);
    p.build.max_leaf = 4; /* fine for rotations, not for insertion */
    CHECK(job_params_check(&p, err, sizeof err) == PARAM_LEAF_SIZE);
    p.opt.method = OPT_ROTATION;
    CHECK(job_params_check(&p, err, sizeof err) == PARAM_NONE);
    p.opt.epsilon = 1; /* [0, 1): the CLI and the API both refuse 1 */
    CHECK(job_params_check(&p, err, sizeof err) == PARAM_EPSILON);
}

static void t_sets_flags(void)
{
    job_params p;
    job_params_default(&p);
    param_apply_given(&p, PARAM_BIT(PARAM_COLLAPSE_LEAF) | PARAM_BIT(PARAM_EYE));
    CHECK(p.collapse && p.rp.has_camera && !p.rp.has_light && !p.render);
    job_params_default(&p); /* collapse given (false) with collapse_leaf stays false */
    param_apply_given(&p, PARAM_BIT(PARAM_COLLAPSE_LEAF) | PARAM_BIT(PARAM_COLLAPSE));
    CHECK(!p.collapse);
    param_apply_given(&p, PARAM_BIT(PARAM_RENDER) | PARAM_BIT(PARAM_LIGHT));
    CHECK(p.render && p.rp.has_light);
}

static int sink(void *ctx, const void *data, size_t len)
{
    return membuf_append(ctx, data, len);
}

static void write_params(const job_params *p, int request, membuf *b)
{
    json_out j;
    json_init(&j, sink, b, 0);
    json_obj_begin(&j);
    job_params_write_members(&j, p, request);
    json_obj_end(&j);
    json_finish(&j);
}

/* Shape of the writer's output: nesting from the paths, render null when
 * off, vec3 only when set, zero time limit left out of requests. */
static void t_writer(void)
{
    job_params p;
    job_params_default(&p);
    membuf b = {0};
    write_params(&p, 0, &b);
    const char *s = membuf_text(&b);
    CHECKF(!strncmp(s, "{\"builder\":\"sah_binned\",\"leaf_size\":1,\"optimizer\":{\"method\":"
                       "\"insertion\",\"selection\":\"comb\",\"batch\":0.01},\"termination\":{"
                       "\"max_iterations\":5000,\"time_limit_s\":0,\"target_cost\":0,"
                       "\"converge\":{\"window\":1000,\"epsilon\":0.0001}},",
                   150),
           "%s", s);
    CHECKF(strstr(s, "\"render\":null,\"seed\":1,\"threads\":1}"), "%s", s);
    CHECK(!strstr(s, "\"eye\""));
    membuf_free(&b);
    write_params(&p, 1, &b);
    CHECKF(!strstr(membuf_text(&b), "time_limit_s"), "%s", membuf_text(&b));
    membuf_free(&b);
    p.render = 1;
    p.rp.has_light = 1;
    p.opt.time_limit_s = 2;
    write_params(&p, 1, &b);
    s = membuf_text(&b);
    CHECKF(strstr(s, "\"render\":{\"width\":640,\"height\":480,") && strstr(s, "\"light\":[") &&
               !strstr(s, "\"eye\"") && strstr(s, "\"time_limit_s\":2,"),
           "%s", s);
    membuf_free(&b);
}

static void t_membuf(void)
{
    membuf b = {0};
    CHECK(!strcmp(membuf_text(&b), ""));
    for (int i = 0; i < 5000; i++)
        CHECK(membuf_append(&b, "ab", 2) == 0);
    CHECK(b.len == 10000 && b.data[10000] == 0 && !memcmp(b.data + 9998, "ab", 2));
    membuf_free(&b);
    b.limit = 5;
    CHECK(membuf_append(&b, "abc", 3) == 0 && membuf_append(&b, "abc", 3) != 0 && b.failed);
    CHECK(membuf_append(&b, "", 0) != 0 && !strcmp(membuf_text(&b), "abc")); /* sticky */
    membuf_free(&b);
}

static void t_job_states(void)
{
    CHECK(JOB_STATE_COUNT == 6 && !strcmp(job_state_name(0), "queued"));
    CHECK(job_state_name(JOB_STATE_COUNT) == NULL && job_state_name(-1) == NULL);
    CHECK(job_state_valid("interrupted") && !job_state_valid("Done") && !job_state_valid(NULL));
    CHECK(job_state_final("done") && job_state_final("cancelled") && !job_state_final("running"));
    CHECK(!job_state_final("queued") && !job_state_final(NULL));
}

static const test_case TESTS[] = {
    {"params_rows_well_formed", t_rows_well_formed},
    {"params_defaults_agree_with_modules", t_defaults_agree_with_modules},
    {"params_check_names_the_row", t_check_names_the_row},
    {"params_sets_flags", t_sets_flags},
    {"params_writer", t_writer},
    {"params_membuf", t_membuf},
    {"params_job_states", t_job_states},
    {NULL, NULL},
};

TEST_MAIN(TESTS)
