/* test_server_units.c - unit tests of the daemon's pure parts: SHA-256, ids,
 * constant-time compare, strict JSON parsing, the job parameter parser (CLI
 * defaults, every field, caps, round trip of the effective parameters, each
 * kind of rejection) and the mesh format mapping. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "batch_params.h"
#include "job_params.h"
#include "json_util.h"
#include "meshfmt.h"
#include "sha256.h"
#include "testlib.h"
#include "util.h"

static void sha_hex(const char *s, size_t n, char out[65])
{
    srv_sha256 c;
    srv_sha256_init(&c);
    srv_sha256_update(&c, s, n);
    srv_sha256_final_hex(&c, out);
}

static void t_sha256_vectors(void)
{
    char h[65];
    sha_hex("", 0, h);
    CHECK(!strcmp(h, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"));
    sha_hex("abc", 3, h);
    CHECK(!strcmp(h, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"));
    const char *m = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    sha_hex(m, strlen(m), h);
    CHECK(!strcmp(h, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"));
}

static void t_sha256_incremental(void)
{
    /* one million 'a' fed in uneven pieces */
    char *a = malloc(1000000);
    CHECK(a);
    memset(a, 'a', 1000000);
    srv_sha256 c;
    srv_sha256_init(&c);
    size_t off = 0, step = 1;
    while (off < 1000000) {
        size_t n = step < 1000000 - off ? step : 1000000 - off;
        srv_sha256_update(&c, a + off, n);
        off += n;
        step = step * 3 % 1021 + 1;
    }
    char h[65];
    srv_sha256_final_hex(&c, h);
    free(a);
    CHECK(!strcmp(h, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"));
}

static void t_ids(void)
{
    char a[ID_BUF], b[ID_BUF];
    CHECK(util_new_id('j', a) == 0 && util_new_id('j', b) == 0);
    CHECK(strlen(a) == ID_LEN && strcmp(a, b) != 0);
    CHECK(util_id_valid('j', a) && !util_id_valid('m', a));
    CHECK(util_id_valid('m', "m_abcdefghijklmnopqrst"));
    CHECK(!util_id_valid('m', "m_abcdefghijklmnopqrs"));   /* short */
    CHECK(!util_id_valid('m', "m_abcdefghijklmnopqrstu")); /* long */
    CHECK(!util_id_valid('m', "m_abcdefghijklmnopqrs1"));  /* 1 is not base32 */
    CHECK(!util_id_valid('m', "m_ABCDEFGHIJKLMNOPQRST"));
    CHECK(!util_id_valid('m', "m_../../../../etc/pass"));
    CHECK(!util_id_valid('m', NULL) && !util_id_valid('m', ""));
}

static void t_ct_equal(void)
{
    CHECK(util_ct_equal("secret", 6, "secret", 6));
    CHECK(!util_ct_equal("secreT", 6, "secret", 6));
    CHECK(!util_ct_equal("secre", 5, "secret", 6));
    CHECK(!util_ct_equal("secrets", 7, "secret", 6));
    CHECK(!util_ct_equal("", 0, "x", 1));
}

static void t_json_errors(void)
{
    size_t pos;
    int line, col;
    cJSON *j = json_parse("{\"a\": 1}", 8, &pos, &line, &col);
    CHECK(j);
    cJSON_Delete(j);
    CHECK(!json_parse("{\"a\": 1} x", 10, &pos, &line, &col));
    CHECK(pos == 9 && line == 1 && col == 10);
    CHECK(!json_parse("{\n  \"a\": ,\n}", 12, &pos, &line, &col));
    CHECKF(line == 2, "line %d", line);
    CHECK(!json_parse("", 0, &pos, &line, &col) && pos == 0);
    CHECK(!json_parse("{\"a\": NaN}", 10, &pos, &line, &col));
    CHECK(!json_parse("{\"a\": Infinity}", 15, &pos, &line, &col));
}

static const srv_limits LIM = {1 << 20, 1 << 16, 1000000, 60, 1000000, 1024, 4, 10, 10, 10, 1000};

static int parse(const char *txt, jp_result *r, jp_error *e)
{
    return jp_parse(txt, strlen(txt), &LIM, 1, r, e);
}

#define MID "\"mesh_id\": \"m_abcdefghijklmnopqrst\""

static void t_params_defaults_are_the_cli_defaults(void)
{
    jp_result r;
    jp_error e;
    CHECKF(parse("{" MID "}", &r, &e) == 0, "%s", e.msg);
    job_params d;
    job_params_default(&d);
    CHECK(r.p.build.builder == d.build.builder && r.p.build.max_leaf == d.build.max_leaf);
    CHECK(r.p.opt.method == d.opt.method && r.p.opt.selection == d.opt.selection);
    CHECK(r.p.opt.batch == d.opt.batch && r.p.opt.seed == d.opt.seed);
    CHECK(r.p.opt.window == d.opt.window && r.p.opt.epsilon == d.opt.epsilon);
    /* no limit -> the cap; a limit under the cap stays */
    CHECK(r.p.opt.max_iterations ==
          (d.opt.max_iterations == 0 || d.opt.max_iterations > LIM.max_iterations
               ? LIM.max_iterations
               : d.opt.max_iterations));
    CHECK(r.p.opt.time_limit_s == LIM.max_time_limit_s);    /* none -> the cap */
    CHECK(r.p.build.cost.ct == 1 && r.p.build.cost.ci == 1);
    CHECK(!r.p.collapse && r.p.collapse_leaf == d.collapse_leaf && !r.p.render);
    CHECK(cJSON_GetArraySize(r.clamped) == 0); /* defaults are not "clamped" */
    CHECK(!strcmp(r.mesh_id, "m_abcdefghijklmnopqrst"));
    jp_free(&r);
}

static void t_params_every_field(void)
{
    const char *txt =
        "{" MID ", \"builder\": \"median\", \"leaf_size\": 1,"
        "\"optimizer\": {\"method\": \"rotation\", \"selection\": \"random\", \"batch\": 0.05},"
        "\"termination\": {\"max_iterations\": 77, \"time_limit_s\": 2.5, \"target_cost\": 12.5,"
        "  \"converge\": {\"window\": 10, \"epsilon\": 0.001}},"
        "\"cost_model\": {\"ct\": 1.5, \"ci\": 2}, \"collapse\": true, \"collapse_leaf\": 4,"
        "\"render\": {\"width\": 64, \"height\": 32, \"shadows\": false, \"repeats\": 2,"
        "  \"eye\": [0, 0, 5], \"target\": [0, 0, 0], \"up\": [0, 1, 0], \"fov\": 30,"
        "  \"light\": [1, 2, 3], \"image\": false, \"heatmap\": true, \"tracer\": \"binary\"},"
        "\"seed\": 9007199254740991, \"threads\": 3}";
    jp_result r;
    jp_error e;
    CHECKF(parse(txt, &r, &e) == 0, "%s (%s)", e.msg, e.field);
    const job_params *p = &r.p;
    CHECK(p->build.builder == BVH_BUILD_MEDIAN && p->opt.method == OPT_ROTATION);
    CHECK(p->opt.selection == OPT_SEL_RANDOM && p->opt.batch == 0.05);
    CHECK(p->opt.max_iterations == 77 && p->opt.time_limit_s == 2.5 && p->opt.target_cost == 12.5);
    CHECK(p->opt.window == 10 && p->opt.epsilon == 0.001);
    CHECK(p->build.cost.ct == 1.5 && p->build.cost.ci == 2); /* the one cost model */
    CHECK(p->collapse && p->collapse_leaf == 4);
    CHECK(p->render && p->rp.width == 64 && p->rp.height == 32 && !p->rp.shadows);
    CHECK(p->rp.repeats == 2 && p->rp.has_camera && p->rp.eye[2] == 5 && p->rp.fov_deg == 30);
    CHECK(p->rp.has_light && p->rp.light[1] == 2 && !p->want_image && p->want_heatmap);
    CHECK(p->rp.tracer == RENDER_TRACER_BINARY);
    CHECK(p->opt.seed == 9007199254740991ull && p->opt.threads == 3); /* the one thread count */
    jp_free(&r);
}

static void t_params_caps(void)
{
    jp_result r;
    jp_error e;
    CHECKF(parse("{" MID ", \"termination\": {\"max_iterations\": 0, \"time_limit_s\": 500},"
                 " \"threads\": 64}",
                 &r, &e) == 0,
           "%s", e.msg);
    CHECK(r.p.opt.time_limit_s == 60 && r.p.opt.max_iterations == 1000000 && r.p.opt.threads == 4);
    char *s = cJSON_PrintUnformatted(r.clamped);
    CHECKF(!strcmp(s, "[\"termination.time_limit_s\",\"termination.max_iterations\",\"threads\"]"),
           "%s", s);
    free(s);
    jp_free(&r);
    CHECK(parse("{" MID ", \"render\": {\"width\": 2048}}", &r, &e) != 0);
    CHECK(e.status == 422 && !strcmp(e.field, "render.width"));
}

/* The effective parameters are valid parameters that parse to the same job. */
static void t_params_round_trip(void)
{
    const char *txt = "{" MID ", \"builder\": \"sah_sweep\", \"optimizer\": {\"batch\": 0.3},"
                      "\"termination\": {\"target_cost\": 3}, \"collapse_leaf\": 6,"
                      "\"render\": {\"width\": 10, \"height\": 20, \"eye\": [1, 2, 3], \"tracer\": \"binary\"},"
                      "\"seed\": 42}";
    jp_result a, b;
    jp_error e;
    CHECKF(parse(txt, &a, &e) == 0, "%s", e.msg);
    char *eff = cJSON_PrintUnformatted(a.effective);
    CHECK(eff);
    int rc = parse(eff, &b, &e);
    CHECKF(rc == 0, "%s: %s", eff, e.msg);
    char *eff2 = cJSON_PrintUnformatted(b.effective);
    CHECKF(!strcmp(eff, eff2), "%s\n%s", eff, eff2);
    CHECK(b.p.build.builder == BVH_BUILD_SAH_SWEEP && b.p.opt.batch == 0.3);
    CHECK(b.p.collapse && b.p.collapse_leaf == 6 && b.p.rp.has_camera && b.p.rp.eye[1] == 2);
    CHECK(b.p.opt.seed == 42 && b.p.opt.target_cost == 3 && b.p.rp.tracer == RENDER_TRACER_BINARY);
    free(eff);
    free(eff2);
    jp_free(&a);
    jp_free(&b);
}

typedef struct bad_case {
    const char *json;
    unsigned status;
    const char *code, *field;
} bad_case;

static void t_params_rejections(void)
{
    static const bad_case C[] = {
        {"{" MID ", \"x\": 1}", 422, "unknown_field", "x"},
        {"{" MID ", \"optimizer\": {\"method\": \"insertion\", \"foo\": 1}}", 422, "unknown_field",
         "optimizer.foo"},
        {"{" MID ", \"seed\": 1, \"seed\": 1}", 422, "duplicate_field", "seed"},
        {"{" MID ", \"cost_model\": {\"ct\": 1, \"ct\": 2}}", 422, "duplicate_field", "cost_model.ct"},
        {"{" MID ", \"seed\": -1}", 422, "out_of_range", "seed"},
        {"{" MID ", \"seed\": 9007199254740993}", 422, "out_of_range", "seed"},
        {"{" MID ", \"seed\": 1.5}", 422, "invalid_type", "seed"},
        {"{" MID ", \"seed\": \"1\"}", 422, "invalid_type", "seed"},
        {"{" MID ", \"threads\": 0}", 422, "out_of_range", "threads"},
        {"{" MID ", \"collapse\": 1}", 422, "invalid_type", "collapse"},
        {"{" MID ", \"optimizer\": 3}", 422, "invalid_type", "optimizer"},
        {"{" MID ", \"optimizer\": {\"selection\": \"best\"}}", 422, "invalid_value",
         "optimizer.selection"},
        {"{" MID ", \"optimizer\": {\"batch\": 0}}", 422, "out_of_range", "optimizer.batch"},
        {"{" MID ", \"termination\": {\"time_limit_s\": -1}}", 422, "out_of_range",
         "termination.time_limit_s"},
        {"{" MID ", \"termination\": {\"converge\": {\"epsilon\": 1}}}", 422, "out_of_range",
         "termination.converge.epsilon"},
        {"{" MID ", \"cost_model\": {\"ci\": 1e999}}", 422, "out_of_range", "cost_model.ci"},
        {"{" MID ", \"leaf_size\": 256}", 422, "out_of_range", "leaf_size"},
        {"{" MID ", \"leaf_size\": 2}", 422, "invalid_value", "leaf_size"},
        {"{" MID ", \"render\": {\"tracer\": \"wide\"}}", 422, "invalid_value", "render.tracer"},
        /* enum names are case-sensitive in the API (the CLI takes any case) */
        {"{" MID ", \"builder\": \"MEDIAN\"}", 422, "invalid_value", "builder"},
        {"{" MID ", \"optimizer\": {\"selection\": \"Comb\"}}", 422, "invalid_value",
         "optimizer.selection"},
        {"{" MID ", \"render\": {\"tracer\": \"FAST\"}}", 422, "invalid_value", "render.tracer"},
        {"{" MID ", \"render\": {\"tracer\": 1}}", 422, "invalid_type", "render.tracer"},
        {"{" MID ", \"render\": {\"light\": [1, 2, \"3\"]}}", 422, "invalid_type", "render.light"},
        {"{" MID ", \"render\": {\"fov\": 180}}", 422, "out_of_range", "render.fov"},
        {"{" MID ", \"render\": true}", 422, "invalid_type", "render"},
        {"{\"mesh_id\": 5}", 422, "invalid_type", "mesh_id"},
        {"{\"mesh_id\": \"m_x\"}", 422, "invalid_value", "mesh_id"},
        {"{}", 422, "missing_field", "mesh_id"},
        {"[]", 422, "invalid_type", ""},
        {"{" MID ",}", 400, "invalid_json", ""},
        {"{" MID " \"seed\": 1}", 400, "invalid_json", ""},
    };
    for (size_t i = 0; i < sizeof C / sizeof C[0]; i++) {
        jp_result r;
        jp_error e;
        int rc = parse(C[i].json, &r, &e);
        CHECKF(rc != 0, "accepted: %s", C[i].json);
        CHECKF(e.status == C[i].status && !strcmp(e.code, C[i].code) && !strcmp(e.field, C[i].field),
               "%s: got %u %s '%s' (%s)", C[i].json, e.status, e.code, e.field, e.msg);
        CHECKF(e.msg[0], "no message for %s", C[i].json);
    }
}

static void t_params_null_is_default(void)
{
    jp_result r;
    jp_error e;
    CHECKF(parse("{" MID ", \"builder\": null, \"render\": null, \"optimizer\": {\"batch\": null},"
                 " \"seed\": null}",
                 &r, &e) == 0,
           "%s", e.msg);
    CHECK(r.p.build.builder == BVH_BUILD_SAH_BINNED && !r.p.render && r.p.opt.batch == 0.01);
    CHECK(r.p.opt.seed == 1);
    jp_free(&r);
}

static void t_params_multipart_mode(void)
{
    jp_result r;
    jp_error e;
    CHECK(jp_parse("{}", 2, &LIM, 0, &r, &e) == 0 && r.mesh_id[0] == 0);
    jp_free(&r);
    const char *t = "{" MID "}";
    CHECK(jp_parse(t, strlen(t), &LIM, 0, &r, &e) != 0 && !strcmp(e.field, "mesh_id"));
}

static void t_meshfmt(void)
{
    mesh_format f;
    CHECK(meshfmt_from_ctype("model/obj", &f) && f == MESH_FMT_OBJ);
    CHECK(meshfmt_from_ctype("Model/STL; charset=binary", &f) && f == MESH_FMT_STL);
    CHECK(meshfmt_from_ctype("application/ply", &f) && f == MESH_FMT_PLY);
    CHECK(meshfmt_from_ctype(NULL, &f) && f == MESH_FMT_AUTO);
    CHECK(meshfmt_from_ctype("application/octet-stream", &f) && f == MESH_FMT_AUTO);
    CHECK(!meshfmt_from_ctype("image/png", &f));
    CHECK(meshfmt_from_filename("bunny.OFF", &f) && f == MESH_FMT_OFF);
    CHECK(!meshfmt_from_filename("bunny", &f) && !meshfmt_from_filename("a.gltf", &f));
}

/* ---- POST /v1/batches bodies ---- */

#define MA "m_aaaaaaaaaaaaaaaaaaaa"
#define MB "m_bbbbbbbbbbbbbbbbbbbb"

/* A member's effective value at a dotted path, as a number (NAN when absent). */
static double eff_num(const bp_result *r, size_t k, const char *path)
{
    cJSON *o = json_parse_trusted(r->params[k]), *v = o;
    char key[64];
    while (v && *path) {
        size_t n = strcspn(path, ".");
        snprintf(key, sizeof key, "%.*s", (int)n, path);
        v = cJSON_GetObjectItemCaseSensitive(v, key);
        path += n + (path[n] == '.');
    }
    double x = cJSON_IsNumber(v) ? v->valuedouble : NAN;
    cJSON_Delete(o);
    return x;
}

static int bp(const char *t, bp_result *r, jp_error *e)
{
    return bp_parse(t, strlen(t), &LIM, r, e);
}

static void t_batch_params_merge(void)
{
    bp_result r;
    jp_error e;
    const char *t = "{\"mesh_ids\": [\"" MA "\", \"" MB "\"], \"params\": {\"termination\": "
                    "{\"max_iterations\": 5, \"time_limit_s\": 2}, \"render\": {\"width\": 32}}, "
                    "\"overrides\": {\"" MB "\": {\"termination\": {\"max_iterations\": 7}, "
                    "\"render\": null}}}";
    CHECKF(bp(t, &r, &e) == 0, "%s: %s", e.field, e.msg);
    if (r.n != 2)
        return;
    /* objects merge member by member; null replaces (no render) */
    CHECK(eff_num(&r, 0, "termination.max_iterations") == 5);
    CHECK(eff_num(&r, 1, "termination.max_iterations") == 7);
    CHECK(eff_num(&r, 1, "termination.time_limit_s") == 2);
    CHECK(eff_num(&r, 0, "render.width") == 32 && isnan(eff_num(&r, 1, "render.width")));
    CHECK(strstr(r.params[1], MB) != NULL && !r.skip_done);
    char fp[65];
    memcpy(fp, r.fingerprint, sizeof fp);
    bp_free(&r);
    /* the fingerprint is of what runs: member order of objects does not change it */
    const char *t2 = "{\"overrides\": {\"" MB "\": {\"render\": null, \"termination\": "
                     "{\"max_iterations\": 7}}}, \"params\": {\"render\": {\"width\": 32}, "
                     "\"termination\": {\"time_limit_s\": 2, \"max_iterations\": 5}}, "
                     "\"mesh_ids\": [\"" MA "\", \"" MB "\"]}";
    CHECK(bp(t2, &r, &e) == 0 && !strcmp(fp, r.fingerprint));
    bp_free(&r);
    const char *t3 = "{\"mesh_ids\": [\"" MA "\", \"" MB "\"], \"skip_done\": true}";
    const char *t4 = "{\"mesh_ids\": [\"" MA "\", \"" MB "\"]}";
    char fp3[65];
    CHECK(bp(t3, &r, &e) == 0 && r.skip_done);
    memcpy(fp3, r.fingerprint, sizeof fp3);
    bp_free(&r);
    CHECK(bp(t4, &r, &e) == 0 && strcmp(fp3, r.fingerprint) && strcmp(fp, r.fingerprint));
    bp_free(&r);
}

static void t_batch_params_rejections(void)
{
    static const struct {
        const char *body, *code, *field;
    } bad[] = {
        {"{\"mesh_ids\": []}", "invalid_value", "mesh_ids"},
        {"{}", "missing_field", "mesh_ids"},
        {"{\"mesh_ids\": \"" MA "\"}", "invalid_type", "mesh_ids"},
        {"{\"mesh_ids\": [\"" MA "\", \"m_x\"]}", "invalid_value", "mesh_ids[1]"},
        {"{\"mesh_ids\": [\"" MA "\", \"" MB "\", \"" MA "\"]}", "duplicate_mesh", "mesh_ids[2]"},
        {"{\"mesh_ids\": [\"" MA "\"], \"params\": {" MID "}}", "unknown_field", "params.mesh_id"},
        {"{\"mesh_ids\": [\"" MA "\"], \"params\": {\"builder\": \"MEDIAN\"}}", "invalid_value",
         "params.builder"},
        {"{\"mesh_ids\": [\"" MA "\"], \"overrides\": {\"" MB "\": {}}}", "unknown_mesh",
         "overrides." MB},
        {"{\"mesh_ids\": [\"" MA "\"], \"overrides\": {\"" MA "\": {\"seed\": -1}}}", "out_of_range",
         "overrides." MA ".seed"},
        {"{\"mesh_ids\": [\"" MA "\"], \"overrides\": {\"" MA "\": 3}}", "invalid_type",
         "overrides." MA},
        {"{\"mesh_ids\": [\"" MA "\"], \"skip_done\": 1}", "invalid_type", "skip_done"},
        {"{\"mesh_ids\": [\"" MA "\"], \"mesh_ids\": [\"" MA "\"]}", "duplicate_field", "mesh_ids"},
        {"{\"mesh_ids\": [\"" MA "\"], \"meshes\": 1}", "unknown_field", "meshes"},
        {"[]", "invalid_type", ""},
    };
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        bp_result r;
        jp_error e;
        int rc = bp(bad[k].body, &r, &e);
        CHECKF(rc != 0 && e.status == 422 && !strcmp(e.code, bad[k].code) &&
                   !strcmp(e.field, bad[k].field),
               "%s: got %d %s '%s'", bad[k].body, e.status, e.code, e.field);
        if (rc == 0)
            bp_free(&r);
    }
    /* over the cap */
    srv_limits two = LIM;
    two.max_batch_jobs = 2;
    bp_result r;
    jp_error e;
    const char *t = "{\"mesh_ids\": [\"" MA "\", \"" MB "\", \"m_cccccccccccccccccccc\"]}";
    CHECK(bp_parse(t, strlen(t), &two, &r, &e) != 0 && !strcmp(e.code, "too_many_meshes"));
    CHECK(bp("{\"mesh_ids\": [", &r, &e) != 0 && e.status == 400 && e.position >= 0);
}

static const test_case TESTS[] = {
    {"server_sha256_vectors", t_sha256_vectors},
    {"server_sha256_incremental", t_sha256_incremental},
    {"server_ids", t_ids},
    {"server_ct_equal", t_ct_equal},
    {"server_json_errors", t_json_errors},
    {"server_params_defaults", t_params_defaults_are_the_cli_defaults},
    {"server_params_every_field", t_params_every_field},
    {"server_params_caps", t_params_caps},
    {"server_params_round_trip", t_params_round_trip},
    {"server_params_rejections", t_params_rejections},
    {"server_params_null_default", t_params_null_is_default},
    {"server_params_multipart", t_params_multipart_mode},
    {"server_meshfmt", t_meshfmt},
    {"server_batch_params_merge", t_batch_params_merge},
    {"server_batch_params_rejections", t_batch_params_rejections},
    {NULL, NULL},
};

TEST_MAIN(TESTS)
