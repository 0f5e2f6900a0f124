/* fuzz_seeds.c - writes the generated part of the fuzz seed corpora.
 *
 * Usage: fuzz_seeds OUTDIR [FIXTURE...]
 * Creates OUTDIR/<harness>/ for every harness and fills it with small inputs:
 * tiny generated meshes (core/gen.h) written as OBJ, PLY (ASCII and both
 * binary byte orders, several property types), STL (ASCII, binary) and OFF;
 * trees built over them and written by bvh_write_json / bvh_write_binary;
 * number tokens; job-parameter bodies; floats, doubles and strings for the
 * JSON writer. Each FIXTURE file is copied to the
 * directory of its extension's loader and to the auto-detection one.
 * Deterministic (fixed seeds): the same files on every run. */
#include <errno.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "build.h"
#include "bvh.h"
#include "bvh_io.h"
#include "gen.h"
#include "mesh.h"

static const char *outdir;

static const char *const HARNESSES[] = {"fuzz_obj",      "fuzz_ply",       "fuzz_stl",
                                        "fuzz_off",      "fuzz_mesh_auto", "fuzz_bvh_read",
                                        "fuzz_parse_num", "fuzz_job_params", "fuzz_json_out",
                                        NULL};

static void die(const char *what)
{
    fprintf(stderr, "fuzz_seeds: %s: %s\n", what, strerror(errno));
    exit(1);
}

/* A growable byte buffer. */
typedef struct sbuf {
    unsigned char *p;
    size_t len, cap;
} sbuf;

static void sb_put(sbuf *b, const void *d, size_t n)
{
    if (b->len + n > b->cap) {
        size_t nc = b->cap ? b->cap * 2 : 1024;
        while (nc < b->len + n)
            nc *= 2;
        b->p = realloc(b->p, nc);
        if (!b->p)
            die("out of memory");
        b->cap = nc;
    }
    memcpy(b->p + b->len, d, n);
    b->len += n;
}

static void sb_printf(sbuf *b, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void sb_printf(sbuf *b, const char *fmt, ...)
{
    char tmp[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n < 0 || (size_t)n >= sizeof tmp)
        die("seed line too long");
    sb_put(b, tmp, (size_t)n);
}

static void sb_u8(sbuf *b, unsigned v)
{
    unsigned char c = (unsigned char)v;
    sb_put(b, &c, 1);
}

/* Writes the n bytes of an integer or float in the chosen byte order. */
static void sb_raw(sbuf *b, const void *v, size_t n, int big)
{
    unsigned char t[8];
    memcpy(t, v, n);
    if (big)
        for (size_t i = 0; i < n / 2; i++) {
            unsigned char x = t[i];
            t[i] = t[n - 1 - i];
            t[n - 1 - i] = x;
        }
    sb_put(b, t, n);
}

static void sb_u32(sbuf *b, uint32_t v, int big) { sb_raw(b, &v, 4, big); }
static void sb_f32(sbuf *b, float v, int big) { sb_raw(b, &v, 4, big); }

static int sb_write_fn(void *ctx, const void *data, size_t len)
{
    sb_put(ctx, data, len);
    return 0;
}

static void save(const char *harness, const char *name, const void *d, size_t n)
{
    char path[4096];
    snprintf(path, sizeof path, "%s/%s/%s", outdir, harness, name);
    FILE *f = fopen(path, "wb");
    if (!f || (n && fwrite(d, 1, n, f) != n) || fclose(f))
        die(path);
}

/* Saves a mesh seed for its loader and for format detection. */
static void save_mesh(const char *fmt, const char *name, const sbuf *b)
{
    char h[64];
    snprintf(h, sizeof h, "fuzz_%s", fmt);
    save(h, name, b->p, b->len);
    save("fuzz_mesh_auto", name, b->p, b->len);
}

static void save_str(const char *harness, const char *name, const char *s)
{
    save(harness, name, s, strlen(s));
}

/* ---- mesh writers ------------------------------------------------------------ */

static void w_obj(const gen_mesh *g, sbuf *b, int style)
{
    sb_printf(b, "# fuzz seed\no seed\n");
    for (uint32_t i = 0; i < g->nverts; i++)
        sb_printf(b, "v %.9g %.9g %.9g\n", g->v[3 * i], g->v[3 * i + 1], g->v[3 * i + 2]);
    if (style == 1)
        sb_printf(b, "vt 0 0\nvn 0 0 1\n");
    for (uint32_t t = 0; t < g->ntris; t++) {
        const uint32_t *i = g->idx + 3 * t;
        if (style == 1)
            sb_printf(b, "f %u/1/1 %u/1/1 %u/1/1\n", i[0] + 1, i[1] + 1, i[2] + 1);
        else if (style == 2)
            sb_printf(b, "f %d %d %d\n", (int)i[0] - (int)g->nverts, (int)i[1] - (int)g->nverts,
                      (int)i[2] - (int)g->nverts);
        else
            sb_printf(b, "f %u %u %u\n", i[0] + 1, i[1] + 1, i[2] + 1);
    }
}

/* PLY: binary: 0 ascii, 1 little, 2 big endian; dbl: double coordinates and
 * an int count / uint indices plus an extra property. */
static void w_ply(const gen_mesh *g, sbuf *b, int binary, int dbl)
{
    static const char *const fmts[] = {"ascii", "binary_little_endian", "binary_big_endian"};
    int big = binary == 2;
    sb_printf(b, "ply\nformat %s 1.0\ncomment fuzz seed\nelement vertex %u\n", fmts[binary],
              g->nverts);
    const char *vt = dbl ? "double" : "float";
    sb_printf(b, "property %s x\nproperty %s y\nproperty %s z\n", vt, vt, vt);
    if (dbl)
        sb_printf(b, "property uchar red\n");
    sb_printf(b, "element face %u\nproperty list %s %s vertex_indices\nend_header\n", g->ntris,
              dbl ? "int" : "uchar", dbl ? "uint" : "int");
    for (uint32_t i = 0; i < g->nverts; i++) {
        const double *v = g->v + 3 * i;
        if (!binary) {
            sb_printf(b, "%.9g %.9g %.9g%s\n", v[0], v[1], v[2], dbl ? " 7" : "");
            continue;
        }
        for (int k = 0; k < 3; k++) {
            if (dbl)
                sb_raw(b, &v[k], 8, big);
            else
                sb_f32(b, (float)v[k], big);
        }
        if (dbl)
            sb_u8(b, 7);
    }
    for (uint32_t t = 0; t < g->ntris; t++) {
        const uint32_t *i = g->idx + 3 * t;
        if (!binary) {
            sb_printf(b, "3 %u %u %u\n", i[0], i[1], i[2]);
            continue;
        }
        if (dbl)
            sb_u32(b, 3, big);
        else
            sb_u8(b, 3);
        for (int k = 0; k < 3; k++)
            sb_u32(b, i[k], big);
    }
}

static void w_stl(const gen_mesh *g, sbuf *b, int binary)
{
    if (!binary)
        sb_printf(b, "solid seed\n");
    else {
        char hdr[80] = "fuzz seed binary stl";
        sb_put(b, hdr, 80);
        sb_u32(b, g->ntris, 0);
    }
    for (uint32_t t = 0; t < g->ntris; t++) {
        const uint32_t *i = g->idx + 3 * t;
        if (!binary) {
            sb_printf(b, " facet normal 0 0 1\n  outer loop\n");
            for (int k = 0; k < 3; k++) {
                const double *v = g->v + 3 * i[k];
                sb_printf(b, "   vertex %.9g %.9g %.9g\n", v[0], v[1], v[2]);
            }
            sb_printf(b, "  endloop\n endfacet\n");
            continue;
        }
        for (int k = 0; k < 3; k++)
            sb_f32(b, 0.0f, 0);
        for (int k = 0; k < 3; k++)
            for (int j = 0; j < 3; j++)
                sb_f32(b, (float)g->v[3 * i[k] + j], 0);
        sb_u8(b, 0);
        sb_u8(b, 0);
    }
    if (!binary)
        sb_printf(b, "endsolid seed\n");
}

static void w_off(const gen_mesh *g, sbuf *b, int style)
{
    sb_printf(b, style ? "COFF\n# fuzz seed\n%u %u 0\n" : "OFF %u %u 0\n", g->nverts, g->ntris);
    for (uint32_t i = 0; i < g->nverts; i++)
        sb_printf(b, style ? "%.9g %.9g %.9g 255 0 0 255\n" : "%.9g %.9g %.9g\n", g->v[3 * i],
                  g->v[3 * i + 1], g->v[3 * i + 2]);
    for (uint32_t t = 0; t < g->ntris; t++) {
        const uint32_t *i = g->idx + 3 * t;
        sb_printf(b, "3 %u %u %u\n", i[0], i[1], i[2]);
    }
}

/* ---- generated meshes and trees --------------------------------------------------- */

static void mesh_seeds(const char *kind, uint32_t tris, uint64_t seed)
{
    gen_mesh g;
    char err[256];
    if (gen_scene(kind, tris, seed, &g, err, sizeof err)) {
        fprintf(stderr, "fuzz_seeds: gen %s: %s\n", kind, err);
        exit(1);
    }
    char name[128];
    for (int s = 0; s < 3; s++) {
        sbuf b = {0};
        w_obj(&g, &b, s);
        snprintf(name, sizeof name, "gen_%s_%u_%d.obj", kind, tris, s);
        save_mesh("obj", name, &b);
        free(b.p);
    }
    for (int bin = 0; bin < 3; bin++)
        for (int dbl = 0; dbl < 2; dbl++) {
            sbuf b = {0};
            w_ply(&g, &b, bin, dbl);
            snprintf(name, sizeof name, "gen_%s_%u_%d%d.ply", kind, tris, bin, dbl);
            save_mesh("ply", name, &b);
            free(b.p);
        }
    for (int bin = 0; bin < 2; bin++) {
        sbuf b = {0};
        w_stl(&g, &b, bin);
        snprintf(name, sizeof name, "gen_%s_%u_%d.stl", kind, tris, bin);
        save_mesh("stl", name, &b);
        free(b.p);
    }
    for (int s = 0; s < 2; s++) {
        sbuf b = {0};
        w_off(&g, &b, s);
        snprintf(name, sizeof name, "gen_%s_%u_%d.off", kind, tris, s);
        save_mesh("off", name, &b);
        free(b.p);
    }

    /* Trees over the mesh: each builder, leaf size 1 and 4. */
    mesh_t m;
    if (gen_to_mesh(&g, &m, err, sizeof err)) {
        fprintf(stderr, "fuzz_seeds: mesh %s: %s\n", kind, err);
        exit(1);
    }
    for (int bl = 0; bl < 3; bl++)
        for (int leaf = 1; leaf <= 4; leaf += 3) {
            bvh_build_opts o;
            bvh_build_opts_default(&o);
            o.builder = (bvh_builder)bl;
            o.max_leaf = (uint32_t)leaf;
            bvh_t t;
            if (bvh_build(&m, &o, &t, err, sizeof err)) {
                fprintf(stderr, "fuzz_seeds: build %s: %s\n", kind, err);
                exit(1);
            }
            for (int bin = 0; bin < 2; bin++) {
                sbuf b = {0};
                int rc = bin ? bvh_write_binary(&t, m.offset, sb_write_fn, &b, err, sizeof err)
                             : bvh_write_json(&t, m.offset, sb_write_fn, &b, err, sizeof err);
                if (rc) {
                    fprintf(stderr, "fuzz_seeds: write %s: %s\n", kind, err);
                    exit(1);
                }
                snprintf(name, sizeof name, "tree_%s_%u_%s_%d.%s", kind, tris,
                         bvh_builder_name(o.builder), leaf, bin ? "bin" : "json");
                save("fuzz_bvh_read", name, b.p, b.len);
                free(b.p);
            }
            bvh_free(&t);
        }
    mesh_free(&m);
    gen_free(&g);
}

/* ---- numbers and job parameters -------------------------------------------------- */

static void number_seeds(void)
{
    static const char *const NUMS[] = {
        "0", "-0", "1", "+1", "3.25", "-0.5", ".5", "5.", "1e10", "1E-5", "2.5e+3",
        "123456789012345678", "1234567890123456789012", "0.1234567890123456789",
        "9007199254740993", "4.9406564584124654e-324", "2.2250738585072011e-308",
        "1.7976931348623157e308", "1e309", "1e-400", "nan", "-inf", "Infinity", "1e", "1e+",
        "3.1+e2", "--1", "0x10", "1.2.3", "00000000000000000000001.5", "1e99999999999"};
    char name[32];
    for (size_t i = 0; i < sizeof NUMS / sizeof NUMS[0]; i++) {
        snprintf(name, sizeof name, "num_%02zu", i);
        save_str("fuzz_parse_num", name, NUMS[i]);
    }
}

static void job_seeds(void)
{
    static const char *const BODIES[] = {
        "{}",
        "{\"mesh_id\":\"m_abcdefghijklmnopqrst\"}",
        "{\"mesh_id\":\"m_abcdefghijklmnopqrst\",\"builder\":\"sah_binned\",\"optimizer\":"
        "{\"method\":\"insertion\",\"selection\":\"comb\",\"batch\":0.01},\"termination\":"
        "{\"max_iterations\":1000,\"time_limit_s\":10,\"converge\":{\"window\":10,\"epsilon\":"
        "0.001}},\"cost_model\":{\"ct\":1,\"ci\":1},\"collapse\":false,\"render\":{\"width\":512,"
        "\"height\":384,\"shadows\":true},\"seed\":1,\"threads\":1}",
        "{\"termination\":{\"time_limit_s\":5},\"render\":{}}",
        "{\"builder\":\"median\",\"leaf_size\":4,\"collapse_leaf\":8,\"optimizer\":{\"method\":"
        "\"rotation\",\"selection\":\"random\"}}",
        "{\"builder\":\"sah_sweep\",\"optimizer\":{\"method\":\"annealing\"},\"termination\":"
        "{\"target_cost\":12.5,\"max_iterations\":null}}",
        "{\"render\":{\"width\":64,\"height\":48,\"repeats\":2,\"eye\":[1,2,3],\"target\":[0,0,0],"
        "\"up\":[0,0,1],\"fov\":60,\"light\":[1,1,1],\"image\":false,\"heatmap\":true}}",
        "{\"seed\":9007199254740991,\"threads\":256,\"collapse\":true}",
        "{\"optimizer\":{\"method\":\"none\"},\"cost_model\":{\"ct\":1e-6,\"ci\":1e6}}",
        "{\"builder\":\"sah_binned\",\"builder\":\"median\"}",
        "{\"termination\":{\"time_limit_s\":1e999}}",
        "[1,2,3]",
        "{\"render\":{\"eye\":[1,2]}}",
        "{\"leaf_size\":1.5}"};
    char name[32];
    for (size_t i = 0; i < sizeof BODIES / sizeof BODIES[0]; i++) {
        snprintf(name, sizeof name, "body_%02zu.json", i);
        save_str("fuzz_job_params", name, BODIES[i]);
    }
}

/* Writer inputs: a count byte (floats low nibble, doubles high), the values,
 * then a string. */
static void json_out_seeds(void)
{
    static const float F[] = {0.0f, -0.0f, 1.0f, 0.1f, 3.4028235e38f, 1.4e-45f, 16777217.0f,
                              1e-38f, 123456.7f, -2.5e-7f};
    static const double D[] = {0.0,     -0.0,    0.1,       1e15, 123456789012345.6,
                               5e-324,  1.7976931348623157e308, -1e-300, 2.0 / 3.0, 1e22};
    static const char *const S[] = {"",
                                    "plain",
                                    "quote\" and \\ back",
                                    "tab\tnl\ncr\r\x01\x1f",
                                    "utf8 \xc3\xa9 \xe2\x82\xac",
                                    "bad utf8 \xff\xfe\x80",
                                    "/slash/ and \x7f"};
    char name[32];
    for (int i = 0; i < 10; i++) {
        sbuf b = {0};
        size_t nf = (size_t)(i % 5) + 1, nd = (size_t)((i * 3) % 6);
        sb_u8(&b, (unsigned)(nf | nd << 4));
        for (size_t k = 0; k < nf; k++)
            sb_put(&b, &F[(i + k) % 10], 4);
        for (size_t k = 0; k < nd; k++)
            sb_put(&b, &D[(i + k) % 10], 8);
        const char *str = S[i % 7];
        sb_put(&b, str, strlen(str));
        snprintf(name, sizeof name, "values_%02d", i);
        save("fuzz_json_out", name, b.p, b.len);
        free(b.p);
    }
    /* A long string: the writer's 4 KiB buffer flushes inside it. */
    sbuf b = {0};
    sb_u8(&b, 0);
    for (int i = 0; i < 700; i++)
        sb_put(&b, i % 9 ? "ab\"c" : "\n", i % 9 ? 4 : 1);
    save("fuzz_json_out", "long_string", b.p, b.len);
    free(b.p);
}

/* ---- fixtures ---------------------------------------------------------------------- */

static void copy_fixture(const char *path)
{
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    const char *ext = strrchr(base, '.');
    if (!ext)
        return;
    ext++;
    if (strcmp(ext, "obj") && strcmp(ext, "ply") && strcmp(ext, "stl") && strcmp(ext, "off"))
        return;
    FILE *f = fopen(path, "rb");
    if (!f)
        die(path);
    sbuf b = {0};
    char tmp[4096];
    size_t n;
    while ((n = fread(tmp, 1, sizeof tmp, f)) > 0)
        sb_put(&b, tmp, n);
    fclose(f);
    char name[300];
    snprintf(name, sizeof name, "fixture_%s", base);
    save_mesh(ext, name, &b);
    free(b.p);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: fuzz_seeds OUTDIR [FIXTURE...]\n");
        return 2;
    }
    outdir = argv[1];
    if (mkdir(outdir, 0777) && errno != EEXIST)
        die(outdir);
    for (int i = 0; HARNESSES[i]; i++) {
        char path[4096];
        snprintf(path, sizeof path, "%s/%s", outdir, HARNESSES[i]);
        if (mkdir(path, 0777) && errno != EEXIST)
            die(path);
    }
    static const struct {
        const char *kind;
        uint32_t tris;
    } SCENES[] = {{"soup", 1},         {"soup", 2},       {"soup", 7},      {"cube", 12},
                  {"sphere", 24},      {"grid", 8},       {"far_offset", 6}, {"degenerate_mix", 10},
                  {"slivers", 6},      {"coplanar", 6},   {"duplicates", 8}, {"multiscale", 8}};
    for (size_t i = 0; i < sizeof SCENES / sizeof SCENES[0]; i++)
        mesh_seeds(SCENES[i].kind, SCENES[i].tris, 1000 + i);
    number_seeds();
    job_seeds();
    json_out_seeds();
    for (int i = 2; i < argc; i++)
        copy_fixture(argv[i]);
    return 0;
}
