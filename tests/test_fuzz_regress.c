/* test_fuzz_regress.c - replays the inputs the fuzzers found (tests/fuzz/regress/<harness>/)
 * through the same checks as the libFuzzer harnesses (tests/fuzz/fuzz_check.h), in the
 * normal build, so `make test` and `make asan` cover them without clang's fuzzer.
 *
 * The daemon's job-parameter inputs (regress/fuzz_job_params) need cJSON and the server
 * objects, so they are replayed by `make fuzz-regress` (tests/fuzz/fuzz.mk) instead.
 * Run from the repository root. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz/fuzz_check.h"
#include "testlib.h"

#define REGRESS_DIR "tests/fuzz/regress"

typedef int (*check_fn)(const uint8_t *data, size_t size, char *why, size_t n);

static int chk_obj(const uint8_t *d, size_t s, char *w, size_t n)
{
    return fz_mesh(d, s, MESH_FMT_OBJ, w, n);
}
static int chk_ply(const uint8_t *d, size_t s, char *w, size_t n)
{
    return fz_mesh(d, s, MESH_FMT_PLY, w, n);
}
static int chk_stl(const uint8_t *d, size_t s, char *w, size_t n)
{
    return fz_mesh(d, s, MESH_FMT_STL, w, n);
}
static int chk_off(const uint8_t *d, size_t s, char *w, size_t n)
{
    return fz_mesh(d, s, MESH_FMT_OFF, w, n);
}
static int chk_auto(const uint8_t *d, size_t s, char *w, size_t n)
{
    return fz_mesh(d, s, MESH_FMT_AUTO, w, n);
}

/* Reads a whole file into an exactly sized allocation (so ASan sees any
 * read past its end, as under libFuzzer). */
static uint8_t *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        return NULL;
    size_t cap = 4096, n = 0;
    uint8_t *buf = malloc(cap);
    size_t r;
    while (buf && (r = fread(buf + n, 1, cap - n, f)) > 0) {
        n += r;
        if (n == cap) {
            uint8_t *nb = realloc(buf, cap * 2);
            if (!nb) {
                free(buf);
                buf = NULL;
                break;
            }
            buf = nb;
            cap *= 2;
        }
    }
    fclose(f);
    if (!buf)
        return NULL;
    uint8_t *exact = malloc(n ? n : 1);
    if (exact && n)
        memcpy(exact, buf, n);
    free(buf);
    *len = n;
    return exact;
}

/* Runs every regular file of REGRESS_DIR/<harness> through fn; returns the
 * number of files run, or -1 after reporting a failure. */
static int replay(const char *harness, check_fn fn)
{
    char dir[512];
    snprintf(dir, sizeof dir, "%s/%s", REGRESS_DIR, harness);
    DIR *dp = opendir(dir);
    if (!dp)
        return 0;
    int count = 0;
    struct dirent *de;
    while ((de = readdir(dp)) != NULL) {
        if (de->d_name[0] == '.')
            continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
        size_t len = 0;
        uint8_t *data = read_all(path, &len);
        if (!data) {
            closedir(dp);
            test_fail(__FILE__, __LINE__, "cannot read %s", path);
            return -1;
        }
        char why[1024] = "";
        int bad = fn(data, len, why, sizeof why);
        free(data);
        if (bad) {
            closedir(dp);
            test_fail(__FILE__, __LINE__, "%s: %s", path, why);
            return -1;
        }
        count++;
    }
    closedir(dp);
    return count;
}

static const struct {
    const char *harness;
    check_fn fn;
} HARNESSES[] = {
    {"fuzz_obj", chk_obj},           {"fuzz_ply", chk_ply},         {"fuzz_stl", chk_stl},
    {"fuzz_off", chk_off},           {"fuzz_mesh_auto", chk_auto},  {"fuzz_bvh_read", fz_bvh},
    {"fuzz_parse_num", fz_parse_num}, {"fuzz_json_out", fz_json_out},
};

/* Every input kept in tests/fuzz/regress/ (harnesses without any pass trivially). */
static void test_regress_replay(void)
{
    DIR *root = opendir(REGRESS_DIR);
    if (!root)
        SKIP(REGRESS_DIR " not found (run from the repository root)");
    closedir(root);
    for (size_t i = 0; i < sizeof HARNESSES / sizeof HARNESSES[0]; i++)
        if (replay(HARNESSES[i].harness, HARNESSES[i].fn) < 0)
            return;
}

/* Found by fuzz_json_out: json_num printed subnormal doubles with 15 digits
 * ("4.94065645841247e-324") where fewer read back exactly ("5e-324"). */
static void test_json_num_subnormal_shortest(void)
{
    static const struct {
        double v;
        const char *want;
    } C[] = {{5e-324, "5e-324"}, {-5e-324, "-5e-324"}, {3e-310, "3e-310"},
             {2.2250738585072009e-308, "2.225073858507201e-308"}, {1e-300, "1e-300"}};
    for (size_t i = 0; i < sizeof C / sizeof C[0]; i++) {
        json_out j;
        fz_text t = {{0}, 0};
        json_init(&j, fz_text_write, &t, 0);
        json_num(&j, C[i].v);
        CHECK(json_finish(&j) == 0);
        CHECKF(strcmp(t.s, C[i].want) == 0, "json_num(%a) = '%s', want '%s'", C[i].v, t.s,
               C[i].want);
    }
}

/* The checks themselves must pass on ordinary inputs, or a regression file
 * "passing" would mean nothing: a fixture, a tree, a number, and bad inputs. */
static void test_checks_accept_good_inputs(void)
{
    char why[1024] = "";
    static const char obj[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n";
    CHECKF(!fz_mesh((const uint8_t *)obj, sizeof obj - 1, MESH_FMT_OBJ, why, sizeof why), "%s",
           why);
    CHECKF(!fz_mesh((const uint8_t *)obj, sizeof obj - 1, MESH_FMT_AUTO, why, sizeof why), "%s",
           why);
    static const char bad[] = "v 0 0 0\nf 1 2 3\n";
    CHECKF(!fz_mesh((const uint8_t *)bad, sizeof bad - 1, MESH_FMT_OBJ, why, sizeof why), "%s",
           why);
    CHECKF(!fz_mesh((const uint8_t *)"x", 1, MESH_FMT_AUTO, why, sizeof why), "%s", why);

    mesh_t m;
    char err[256];
    CHECK(mesh_load_memory(obj, sizeof obj - 1, MESH_FMT_OBJ, NULL, &m, err, sizeof err) == 0);
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    bvh_t t;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == 0);
    fz_buf b = {0};
    CHECK(bvh_write_binary(&t, m.offset, fz_buf_write, &b, err, sizeof err) == 0);
    int bad_bin = fz_bvh(b.p, b.len, why, sizeof why);
    b.len = 0;
    CHECK(bvh_write_json(&t, m.offset, fz_buf_write, &b, err, sizeof err) == 0);
    int bad_json = fz_bvh(b.p, b.len, why, sizeof why);
    free(b.p);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!bad_bin && !bad_json, "%s", why);
    CHECKF(!fz_bvh((const uint8_t *)"{\"x\":1}", 7, why, sizeof why), "%s", why);

    static const char *const nums[] = {"1.5", "-0", "1e-400", "nan", "1e", "0x10",
                                       "12345678901234567890123"};
    for (size_t i = 0; i < sizeof nums / sizeof nums[0]; i++)
        CHECKF(!fz_parse_num((const uint8_t *)nums[i], strlen(nums[i]), why, sizeof why), "%s",
               why);
}

/* The harness checks do catch a broken result: a tree that differs is found. */
static void test_checks_detect_differences(void)
{
    mesh_t m;
    char err[256], why[256] = "";
    static const char obj[] = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n";
    CHECK(mesh_load_memory(obj, sizeof obj - 1, MESH_FMT_OBJ, NULL, &m, err, sizeof err) == 0);
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    bvh_t a, b;
    CHECK(bvh_build(&m, &o, &a, err, sizeof err) == 0);
    CHECK(bvh_copy(&b, &a, err, sizeof err) == 0);
    int same = fz_tree_equal(&a, &b, why, sizeof why);
    b.nodes[b.root].hi[0] += 1.0f;
    int differ = fz_tree_equal(&a, &b, why, sizeof why);
    bvh_free(&a);
    bvh_free(&b);
    mesh_free(&m);
    CHECK(same == 0);
    CHECK(differ == 1);
    CHECK(strstr(why, "box differs") != NULL);
}

static const test_case cases[] = {
    {"regress_replay", test_regress_replay},
    {"json_num_subnormal_shortest", test_json_num_subnormal_shortest},
    {"checks_accept_good_inputs", test_checks_accept_good_inputs},
    {"checks_detect_differences", test_checks_detect_differences},
    {NULL, NULL},
};

TEST_MAIN(cases)
