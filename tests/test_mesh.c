/* test_mesh.c - the mesh module: loaders (OBJ, PLY, STL, OFF), detection,
 * the mesh frame, degeneracy, limits, number parsing and bad input. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "err.h"
#include "mesh.h"
#include "mesh_internal.h"
#include "parse_num.h"
#include "testlib.h"

/* ---- helpers ------------------------------------------------------------------ */

static char g_err[512];

/* Loads a copy of buf in an exactly sized heap block (no NUL after it), so
 * ASan catches any read past the end. */
static int load_lim(const void *buf, size_t len, mesh_format fmt, const mesh_limits *lim,
                    mesh_t *m)
{
    void *copy = malloc(len ? len : 1);
    if (len)
        memcpy(copy, buf, len);
    memset(m, 0x5a, sizeof *m); /* must be overwritten */
    g_err[0] = 0;
    int rc = mesh_load_memory(copy, len, fmt, lim, m, g_err, sizeof g_err);
    free(copy);
    return rc;
}

static int load(const void *buf, size_t len, mesh_format fmt, mesh_t *m)
{
    return load_lim(buf, len, fmt, NULL, m);
}

static int load_str(const char *s, mesh_format fmt, mesh_t *m) { return load(s, strlen(s), fmt, m); }

static int is_zeroed(const mesh_t *m)
{
    static const mesh_t z;
    return memcmp(m, &z, sizeof z) == 0;
}

/* Every index in range, counts sane. */
static int mesh_ok(const mesh_t *m)
{
    if (!m->pos || !m->idx || m->ntris == 0 || m->nverts == 0)
        return 0;
    for (size_t i = 0; i < 3 * (size_t)m->ntris; i++)
        if (m->idx[i] >= m->nverts)
            return 0;
    for (size_t i = 0; i < 3 * (size_t)m->nverts; i++)
        if (!isfinite(m->pos[i]))
            return 0;
    return m->degenerate <= m->ntris;
}

/* Original coordinate k of vertex v. */
static double orig(const mesh_t *m, uint32_t v, int k)
{
    return (double)m->pos[3 * (size_t)v + k] + m->offset[k];
}

/* Checks a failure: non-zero status, *out zeroed, message containing want. */
#define CHECK_FAILS(rc, m, want)                                                                   \
    do {                                                                                           \
        int rc_ = (rc);                                                                            \
        CHECKF(rc_ != 0, "expected failure (%s)", want);                                          \
        CHECKF(is_zeroed(&(m)), "output not zeroed on failure");                                  \
        CHECKF(strstr(g_err, want) != NULL, "message '%s' lacks '%s'", g_err, want);              \
    } while (0)

/* Little byte writer for binary fixtures. */
typedef struct bytes {
    unsigned char *b;
    size_t n, cap;
    int be;
} bytes;

static void put(bytes *w, const void *p, size_t n)
{
    if (w->n + n > w->cap) {
        w->cap = (w->n + n) * 2 + 64;
        w->b = realloc(w->b, w->cap);
    }
    memcpy(w->b + w->n, p, n);
    w->n += n;
}
static void put_str(bytes *w, const char *s) { put(w, s, strlen(s)); }
static void put_uint(bytes *w, uint64_t v, int size)
{
    unsigned char t[8];
    for (int i = 0; i < size; i++)
        t[w->be ? size - 1 - i : i] = (unsigned char)(v >> (8 * i));
    put(w, t, (size_t)size);
}
static void put_f32(bytes *w, float f)
{
    uint32_t u;
    memcpy(&u, &f, 4);
    put_uint(w, u, 4);
}
static void put_f64(bytes *w, double d)
{
    uint64_t u;
    memcpy(&u, &d, 8);
    put_uint(w, u, 8);
}

/* ---- OBJ ------------------------------------------------------------------------ */

static void test_obj_basic(void)
{
    mesh_t m;
    const char *s = "# a square\nv 0 0 0\nv 2 0 0\nv 2 4 0\nv 0 4 -6\nf 1 2 3\nf 1 3 4\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 4 && m.ntris == 2 && m.degenerate == 0);
    CHECK(m.offset[0] == 1 && m.offset[1] == 2 && m.offset[2] == -3);
    CHECK(m.lo[0] == 0 && m.lo[1] == 0 && m.lo[2] == -6);
    CHECK(m.hi[0] == 2 && m.hi[1] == 4 && m.hi[2] == 0);
    CHECK(m.pos[0] == -1 && m.pos[1] == -2 && m.pos[2] == 3);
    CHECK(orig(&m, 3, 2) == -6);
    CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3);
    CHECK(mesh_bytes(&m) == 4 * 12 + 2 * 12);
    float lo[3], hi[3];
    mesh_tri_bounds(&m, 1, lo, hi);
    CHECK(lo[0] == -1 && hi[0] == 1 && lo[1] == -2 && hi[1] == 2 && lo[2] == -3 && hi[2] == 3);
    mesh_free(&m);
    CHECK(m.pos == NULL && m.ntris == 0);
    mesh_free(&m); /* twice is harmless */
}

static void test_obj_index_forms(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\n"
                    "vn 0 0 1\nf 1/1 2/2 3/3\nf 2//1 4//1 3//1\nf 1/1/1 2/2/1 4/3/1\n"
                    "f 3/1/ 2/2/ 1/3/\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 4);
    const uint32_t want[12] = {0, 1, 2, 1, 3, 2, 0, 1, 3, 2, 1, 0};
    for (int i = 0; i < 12; i++)
        CHECKF(m.idx[i] == want[i], "idx[%d] = %u", i, m.idx[i]);
    mesh_free(&m);
}

static void test_obj_negative_indices(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 5 5 5\nf -4 -1 -2\nf 1/-1/-1 -3//-1 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 4);
    CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
    CHECK(m.idx[3] == 0 && m.idx[4] == 3 && m.idx[5] == 2);
    CHECK(m.idx[6] == 0 && m.idx[7] == 1 && m.idx[8] == 3);
    mesh_free(&m);
}

static void test_obj_polygon_fan(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\nf 1 2 3 4 5\nf 5 4 3 2\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 5);
    const uint32_t want[15] = {0, 1, 2, 0, 2, 3, 0, 3, 4, 4, 3, 2, 4, 2, 1};
    for (int i = 0; i < 15; i++)
        CHECKF(m.idx[i] == want[i], "idx[%d] = %u", i, m.idx[i]);
    mesh_free(&m);
}

static void test_obj_crlf_and_no_final_newline(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\r\nv 1 0 0\r\n\r\nv 0 1 0 \r\nf 1 2 3\r\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 1 && m.nverts == 3);
    mesh_free(&m);
    /* no final newline, with the last line in every position of the padded tail */
    for (int pad = 0; pad < 80; pad++) {
        char buf[512];
        int n = snprintf(buf, sizeof buf, "v 0 0 0\nv 1 0 0\nv 0 1 0\n#%*s\nf 1 2 3", pad, "");
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        CHECK(m.ntris == 1 && m.idx[2] == 2);
        mesh_free(&m);
        n = snprintf(buf, sizeof buf, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n#%*s", pad, "");
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        mesh_free(&m);
        n = snprintf(buf, sizeof buf, "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 %d.25", pad);
        CHECKF(load(buf, (size_t)n, MESH_FMT_OBJ, &m) == 0, "pad %d: %s", pad, g_err);
        CHECK(orig(&m, 2, 2) == pad + 0.25);
        mesh_free(&m);
    }
}

static void test_obj_long_lines(void)
{
    /* a 100 KB comment, a vertex line padded with spaces, a 3000-gon */
    const int n = 3000;
    size_t cap = 400000, len = 0;
    char *s = malloc(cap);
    s[len++] = '#';
    memset(s + len, 'x', 100000);
    len += 100000;
    s[len++] = '\n';
    for (int i = 0; i < n; i++) {
        double a = 2 * M_PI * i / n;
        len += (size_t)snprintf(s + len, cap - len, "v%s %.9f %.9f 0\n", i == 0 ? "          " : "",
                                cos(a), sin(a));
    }
    len += (size_t)snprintf(s + len, cap - len, "f");
    for (int i = 1; i <= n; i++)
        len += (size_t)snprintf(s + len, cap - len, " %d", i);
    mesh_t m;
    CHECKF(load(s, len, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.nverts == (uint32_t)n && m.ntris == (uint32_t)n - 2);
    CHECK(m.idx[3 * (n - 3) + 2] == (uint32_t)n - 1);
    CHECK(mesh_ok(&m));
    mesh_free(&m);
    free(s);
}

static void test_obj_ignored_statements(void)
{
    mesh_t m;
    const char *s = "mtllib a.mtl\no thing\ng group1 group2\ns off\nusemtl red\n"
                    "v 0 0 0 1\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0 # comment\n"
                    "vt 0.5 0.5\nvn 0 0 1\nvp 0.1\nl 1 2\np 1\n\tf 1 2 3 # trailing\n"
                    "curv2 1 2\ncstype bspline\n";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 3 && m.ntris == 1);
    mesh_free(&m);
}

static void test_obj_number_formats(void)
{
    mesh_t m;
    const char *s = "v 2. +1 1e+2\nv 2.e-1 .5 -1E2\nv -0 +0.0 1e-2\nv 3.0e0 -.25 1.5E+1\n"
                    "v 0.000000000000000000000000123 1234567890123456789012e-5 -4e-320\n"
                    "f 1 2 3\nf 2 3 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.lo[2] == -100 && m.hi[2] == 100);
    CHECK(m.lo[0] == 0 && m.hi[0] == 3 && m.hi[1] == 1234567890123456789012e-5);
    CHECK(m.lo[1] == -0.25);
    mesh_free(&m);
}

/* Fast path and fallback give exactly strtod's result. */
static void test_parse_num_exact(void)
{
    uint64_t seed = 42;
    char buf[128];
    const char *fmts[] = {"%.17g", "%.6g", "%.7g", "%.9g", "%.3e", "%.15g", "%.1f", "%.20f"};
    for (int i = 0; i < 40000; i++) {
        double x;
        uint64_t r = test_rand(&seed);
        switch (i % 4) {
        case 0: x = (test_randf(&seed) - 0.5) * 2000; break;
        case 1: memcpy(&x, &r, 8); break; /* any bit pattern */
        case 2: x = ldexp(test_randf(&seed), (int)(r % 200) - 100); break;
        default: x = (double)(int64_t)(r >> (r % 60)) / 1000.0; break;
        }
        if (!isfinite(x))
            continue;
        int n = snprintf(buf, sizeof buf - PN_PAD - 2, fmts[(i / 4) % 8], x);
        if (n <= 0 || n >= (int)sizeof buf - PN_PAD - 2)
            continue;
        buf[n] = '\n';
        memset(buf + n + 1, 0, PN_PAD);
        double got = 0, want = strtod(buf, NULL);
        const char *e = pn_double(buf, &got);
        CHECKF(e == buf + n, "%.*s: end at %d", n, buf, e ? (int)(e - buf) : -1);
        CHECKF(memcmp(&got, &want, 8) == 0, "%.*s: got %.17g want %.17g", n, buf, got, want);
    }
    const char *edge[] = {"0",      "-0",   "1e22",   "1e23", "9007199254740993", "4.9e-324",
                          "2.2250738585072011e-308", "1.7976931348623157e308", "1e-400",
                          "123456789012345678901234567890e-10", ".1", "1.", "+.5e+1",
                          "0.00000000000000000000000000000000000000001",
                          "89255.0e-22", "8.9255e-18", "1448997445238699", NULL};
    for (int i = 0; edge[i]; i++) {
        int n = snprintf(buf, sizeof buf, "%s\n", edge[i]);
        memset(buf + n, 0, PN_PAD);
        double got = 0, want = strtod(edge[i], NULL);
        const char *e = pn_double(buf, &got);
        CHECKF(e == buf + n - 1, "%s: bad end", edge[i]);
        CHECKF(memcmp(&got, &want, 8) == 0, "%s: got %.17g want %.17g", edge[i], got, want);
    }
    const char *junk[] = {"", "-", "+", ".", "e5", "1e", "1e+", "-.e1", "x1", NULL};
    for (int i = 0; junk[i]; i++) {
        int n = snprintf(buf, sizeof buf, "%s\n", junk[i]);
        memset(buf + n, 0, PN_PAD);
        double got;
        CHECKF(pn_double(buf, &got) == NULL, "'%s' accepted", junk[i]);
    }
    /* a very long mantissa goes through the fallback */
    char lng[3000];
    memset(lng, '1', 2000);
    strcpy(lng + 2000, "e-1990\n");
    memset(lng + 2007, 0, PN_PAD);
    double got, want = strtod(lng, NULL);
    CHECK(pn_double(lng, &got) == lng + 2006 && got == want);
    int64_t v;
    strcpy(buf, "-12345 ");
    CHECK(pn_int(buf, &v) == buf + 6 && v == -12345);
}

static void test_obj_far_offset_precision(void)
{
    mesh_t m;
    /* a 1 mm triangle 1e7 from the origin, and a partner 1 unit away */
    const char *s = "v 10000000.001 -10000000.000 10000000.000\n"
                    "v 10000000.002 -10000000.000 10000000.000\n"
                    "v 10000000.001 -9999999.999 10000000.0005\n"
                    "v 10000001 -10000001 10000001\n"
                    "f 1 2 3\nf 1 2 4\n";
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(fabs(m.offset[0] - 1e7) < 1 && fabs(m.offset[1] + 1e7) < 1 &&
          fabs(m.offset[2] - 1e7) < 1);
    CHECK(m.degenerate == 0);
    const float *a = m.pos, *b = m.pos + 3, *c = m.pos + 6;
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)b[k] - a[k];
        e2[k] = (double)c[k] - a[k];
    }
    double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
           cz = e1[0] * e2[1] - e1[1] * e2[0];
    double area = 0.5 * sqrt(cx * cx + cy * cy + cz * cz);
    CHECKF(area > 0.4e-6 && area < 0.7e-6, "area %g", area); /* exact: ~0.559e-6 */
    CHECK(fabs(orig(&m, 0, 0) - 10000000.001) < 1e-6);
    CHECK(!mesh_tri_degenerate(&m, 0));
    mesh_free(&m);
}

static void test_degenerate_counting(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 0 0 0\nv 3 3 3\nv 1.5 1.5 1.5\n"
                    "f 1 2 3\n"  /* fine */
                    "f 1 1 2\n"  /* repeated index */
                    "f 1 2 4\n"  /* collinear */
                    "f 1 5 2\n"  /* coincident positions */
                    "f 1 6 7\n"  /* collinear through the origin */
                    "f 2 3 6\n"; /* fine */
    CHECKF(load_str(s, MESH_FMT_OBJ, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 6 && m.degenerate == 4);
    CHECK(!mesh_tri_degenerate(&m, 0) && mesh_tri_degenerate(&m, 1) &&
          mesh_tri_degenerate(&m, 2) && mesh_tri_degenerate(&m, 3) &&
          mesh_tri_degenerate(&m, 4) && !mesh_tri_degenerate(&m, 5));
    mesh_free(&m);
}

static void test_limits(void)
{
    mesh_t m;
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n";
    mesh_limits lim = {1, 0};
    CHECK_FAILS(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m), m, "line 6: more than 1 triangles");
    CHECK(mesh_load_memory(s, strlen(s), MESH_FMT_OBJ, &lim, &m, NULL, 0) == BVH_ELIMIT);
    lim = (mesh_limits){0, 3};
    CHECK_FAILS(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m), m, "line 4: more than 3 vertices");
    CHECK(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m) == BVH_ELIMIT);
    lim = (mesh_limits){2, 4};
    CHECKF(load_lim(s, strlen(s), MESH_FMT_OBJ, &lim, &m) == 0, "%s", g_err);
    mesh_free(&m);
    const char *off = "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
    lim = (mesh_limits){1, 0};
    CHECK(load_lim(off, strlen(off), MESH_FMT_AUTO, &lim, &m) == BVH_ELIMIT);
    CHECKF(strstr(g_err, "line 2") && strstr(g_err, "limit"), "%s", g_err);
    lim = (mesh_limits){0, 2};
    CHECK(load_lim(off, strlen(off), MESH_FMT_AUTO, &lim, &m) == BVH_ELIMIT);
    CHECK(is_zeroed(&m));
}

/* ---- PLY --------------------------------------------------------------------------- */

static void test_ply_ascii(void)
{
    mesh_t m;
    const char *s = "ply\r\nformat ascii 1.0\r\ncomment hello\r\nobj_info x\r\n"
                    "element vertex 5\r\nproperty float x\r\nproperty float y\r\n"
                    "property double z\r\nproperty uchar red\r\nproperty list uchar int junk\r\n"
                    "element edge 1\r\nproperty int a\r\nproperty int b\r\n"
                    "element face 2\r\nproperty uchar flags\r\n"
                    "property list uint8 uint32 vertex_index\r\nend_header\r\n"
                    "0 0 0 255 0\r\n1 0 0 1 2 7 7\r\n1 1 0 3 0\r\n0 1 0 4 1 9\r\n"
                    "0.5 0.5 8 5 0\r\n"
                    "0 1\r\n"
                    "7 4 0 1 2 3\r\n9 3 0 1 4";
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 5 && m.ntris == 3);
    CHECK(m.lo[2] == 0 && m.hi[2] == 8 && orig(&m, 4, 2) == 8);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3 && m.idx[8] == 4);
    mesh_free(&m);
}

/* A binary PLY with mixed types, an extra element and polygons, in either
 * byte order. */
static void make_ply_binary(bytes *w, int be)
{
    memset(w, 0, sizeof *w);
    w->be = be;
    put_str(w, be ? "ply\nformat binary_big_endian 1.0\n" : "ply\nformat binary_little_endian 1.0\n");
    put_str(w, "element vertex 4\nproperty double x\nproperty int16 nx\nproperty float y\n"
               "property list uchar float tex\nproperty int z\n"
               "element material 2\nproperty uchar r\nproperty list ushort uint8 stuff\n"
               "element face 2\nproperty list int uint16 vertex_indices\nproperty float q\n"
               "end_header\n");
    const double v[4][3] = {{1e7 + 0.25, -3, 0}, {1e7 + 1.25, -3, 1}, {1e7 + 1.25, -2, 2},
                            {1e7 + 0.25, -2, 3}};
    for (int i = 0; i < 4; i++) {
        put_f64(w, v[i][0]);
        put_uint(w, 7, 2);
        put_f32(w, (float)v[i][1]);
        put_uint(w, (uint64_t)i, 1); /* i texture values */
        for (int k = 0; k < i; k++)
            put_f32(w, 0.5f);
        put_uint(w, (uint64_t)(int64_t)v[i][2], 4);
    }
    for (int i = 0; i < 2; i++) {
        put_uint(w, 9, 1);
        put_uint(w, 3, 2);
        put_str(w, "abc");
    }
    put_uint(w, 4, 4); /* quad */
    for (int i = 0; i < 4; i++)
        put_uint(w, (uint64_t)i, 2);
    put_f32(w, 1);
    put_uint(w, 3, 4);
    put_uint(w, 3, 2);
    put_uint(w, 1, 2);
    put_uint(w, 0, 2);
    put_f32(w, 1);
}

static void test_ply_binary_both_endians(void)
{
    for (int be = 0; be < 2; be++) {
        bytes w;
        make_ply_binary(&w, be);
        mesh_t m;
        CHECKF(mesh_detect(w.b, w.n) == MESH_FMT_PLY, "detect");
        CHECKF(load(w.b, w.n, MESH_FMT_AUTO, &m) == 0, "be=%d: %s", be, g_err);
        CHECK(m.nverts == 4 && m.ntris == 3);
        CHECK(orig(&m, 1, 0) == 1e7 + 1.25 && orig(&m, 2, 1) == -2 && orig(&m, 3, 2) == 3);
        CHECK(m.offset[0] == 1e7 + 0.75 && m.offset[1] == -2.5 && m.offset[2] == 1.5);
        CHECK(m.idx[0] == 0 && m.idx[1] == 1 && m.idx[2] == 2);
        CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3);
        CHECK(m.idx[6] == 3 && m.idx[7] == 1 && m.idx[8] == 0);
        mesh_free(&m);
        /* every truncation fails cleanly, naming a byte offset */
        for (size_t cut = 0; cut < w.n; cut++) {
            int rc = load(w.b, cut, MESH_FMT_PLY, &m);
            CHECKF(rc != 0 && is_zeroed(&m), "cut %zu accepted", cut);
            CHECKF(strstr(g_err, "byte") || strstr(g_err, "line"), "cut %zu: %s", cut, g_err);
        }
        free(w.b);
    }
}

static void test_ply_bad(void)
{
    mesh_t m;
    const char *hdr = "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
                      "property float x\nproperty float y\nproperty float z\n"
                      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
    size_t h = strlen(hdr);
    bytes w = {0};
    put_str(&w, hdr);
    for (int i = 0; i < 9; i++)
        put_f32(&w, (float)(i % 3 == 0));
    put_uint(&w, 3, 1);
    put_uint(&w, 0, 4);
    put_uint(&w, 1, 4);
    put_uint(&w, 2, 4);
    CHECKF(load(w.b, w.n, MESH_FMT_PLY, &m) == 0, "%s", g_err);
    mesh_free(&m);
    /* NaN coordinate at the second vertex's y */
    float nan = NAN;
    memcpy(w.b + h + 16, &nan, 4);
    char want[64];
    snprintf(want, sizeof want, "byte %zu: vertex coordinate is NaN", h + 16);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    memset(w.b + h + 16, 0, 4);
    /* the face list lies about its length */
    w.b[h + 36] = 200;
    snprintf(want, sizeof want, "byte %zu: truncated face list", h + 36);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    w.b[h + 36] = 2;
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, "has 2 vertices");
    w.b[h + 36] = 3;
    /* index out of range */
    w.b[h + 45] = 3;
    snprintf(want, sizeof want, "byte %zu: face 0: vertex index 3 out of range", h + 45);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_PLY, &m), m, want);
    free(w.b);
    /* absurd counts fail before allocating */
    const char *bomb = "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000000\n"
                       "property float x\nproperty float y\nproperty float z\n"
                       "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
                       "0000000000000000000000000000000000000000";
    CHECK_FAILS(load_str(bomb, MESH_FMT_AUTO, &m), m, "byte");
    CHECK(strstr(g_err, "4000000000000"));
    /* ASCII problems, with line numbers */
    const char *a = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n";
    char buf[1024];
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 nan\n0 1 0\n3 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 11: vertex coordinate is NaN");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: list claims 4 entries but has 3");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1 2 1\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: extra value");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 13: vertex index 3 out of range");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 0\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 9: header claims 3 'vertex' elements");
    snprintf(buf, sizeof buf, "%s0.0000 0.0000 0.0000\n1 0 0\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m,
                "line 11: unexpected end of file after 2 of 3 'vertex' elements");
    snprintf(buf, sizeof buf, "%s0 0 0\n1 0 3.1+e2\n0 1 0\n3 0 1 2\n", a);
    CHECK_FAILS(load_str(buf, MESH_FMT_PLY, &m), m, "line 11: malformed number '3.1+e2'");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 3\n", MESH_FMT_PLY, &m), m,
                "line 4: unexpected end of file in the header");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0 0 0\n",
                         MESH_FMT_PLY, &m),
                m, "line 7: no faces");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                         "property float y\nproperty list uchar int z\nelement face 1\n"
                         "property list uchar int vertex_indices\nend_header\n",
                         MESH_FMT_PLY, &m),
                m, "line 9: vertex element has no scalar 'z' property");
    CHECK_FAILS(load_str("ply\nformat xml 1.0\n", MESH_FMT_PLY, &m), m,
                "line 2: unknown PLY format 'xml'");
    CHECK_FAILS(load_str("ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\n",
                         MESH_FMT_PLY, &m),
                m, "line 4: unknown property type 'quad'");
}

/* ---- STL --------------------------------------------------------------------------- */

static void test_stl_ascii(void)
{
    mesh_t m;
    const char *s = "solid one\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n"
                    "   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid one\n"
                    "solid two\nFACET NORMAL 0 0 -1\nOUTER LOOP\nVERTEX 0 0 5\nVERTEX 0 1 5\n"
                    "VERTEX 1 1 5\nVERTEX 1 0 5\nENDLOOP\nENDFACET\nENDSOLID two";
    CHECK(mesh_detect(s, strlen(s)) == MESH_FMT_STL);
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 7 && m.hi[2] == 5 && m.offset[2] == 2.5);
    CHECK(m.idx[3] == 3 && m.idx[4] == 4 && m.idx[5] == 5 && m.idx[8] == 6);
    mesh_free(&m);
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "endloop\nendfacet\nendsolid\n",
                         MESH_FMT_STL, &m),
                m, "line 6: facet has 2 vertices");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "vertex 0 inf 0\nendloop\nendfacet\nendsolid\n",
                         MESH_FMT_STL, &m),
                m, "line 6: vertex coordinate is infinite");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
                         "vertex 0 1 0\nendloop\n",
                         MESH_FMT_STL, &m),
                m, "line 7: unexpected end of file (expected 'endfacet')");
    CHECK_FAILS(load_str("solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\n",
                         MESH_FMT_STL, &m),
                m, "line 5: unexpected end of file (expected a number)");
    CHECK_FAILS(load_str("solid empty\nendsolid empty\n", MESH_FMT_AUTO, &m), m,
                "line 2: no facets");
}

static void make_stl_binary(bytes *w, uint32_t n, const char *header)
{
    memset(w, 0, sizeof *w);
    char h[80] = {0};
    memcpy(h, header, strlen(header));
    put(w, h, 80);
    put_uint(w, n, 4);
    for (uint32_t i = 0; i < n; i++) {
        for (int k = 0; k < 3; k++)
            put_f32(w, 0);
        for (int v = 0; v < 3; v++)
            for (int k = 0; k < 3; k++)
                put_f32(w, (float)(1e6 + i + (v == k ? 0.5 : 0)));
        put_uint(w, 0, 2);
    }
}

static void test_stl_binary(void)
{
    bytes w;
    /* a header that starts with "solid" must not fool the detection */
    make_stl_binary(&w, 3, "solid but binary");
    mesh_t m;
    CHECK(mesh_detect(w.b, w.n) == MESH_FMT_STL);
    CHECKF(load(w.b, w.n, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 3 && m.nverts == 9 && m.degenerate == 0);
    CHECK(orig(&m, 4, 1) == 1e6 + 1.5 && m.lo[0] == 1e6 && m.hi[0] == 1e6 + 2.5);
    CHECK(m.idx[5] == 5);
    mesh_free(&m);
    /* truncated: the size no longer matches, so the header's "solid" would
     * suggest ASCII, but the content is binary */
    CHECK_FAILS(load(w.b, w.n - 7, MESH_FMT_STL, &m), m, "byte 184: truncated binary STL");
    CHECK_FAILS(load(w.b, 50, MESH_FMT_STL, &m), m, "byte 50: truncated binary STL header");
    float inf = INFINITY;
    memcpy(w.b + 84 + 50 + 12 + 20, &inf, 4);
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_AUTO, &m), m, "byte 166: vertex coordinate is infinite");
    free(w.b);
    make_stl_binary(&w, 0, "empty");
    CHECK_FAILS(load(w.b, w.n, MESH_FMT_STL, &m), m, "byte 80: binary STL with 0 triangles");
    free(w.b);
    make_stl_binary(&w, 4, "limit");
    mesh_limits lim = {3, 0};
    CHECK(load_lim(w.b, w.n, MESH_FMT_STL, &lim, &m) == BVH_ELIMIT && is_zeroed(&m));
    CHECK(strstr(g_err, "byte 80") && strstr(g_err, "limit"));
    free(w.b);
}

/* ---- OFF --------------------------------------------------------------------------- */

static void test_off(void)
{
    mesh_t m;
    const char *s = "# made by hand\nOFF\n# counts follow\n\n5 2 0\n0 0 0\n1 0 0 # first\n"
                    "1 1 0\n0 1 0\n\n0.5 0.5 9\n4 0 1 2 3 255 0 0\n3 0 1 4 0.1 0.2 0.3 1.0\n";
    CHECK(mesh_detect(s, strlen(s)) == MESH_FMT_OFF);
    CHECKF(load_str(s, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.nverts == 5 && m.ntris == 3 && m.hi[2] == 9);
    CHECK(m.idx[3] == 0 && m.idx[4] == 2 && m.idx[5] == 3 && m.idx[8] == 4);
    mesh_free(&m);
    const char *c = "COFF 3 1 0\n0 0 0 1 0 0 1\n1 0 0 0 1 0 1\n0 1 0 0 0 1 1\n3 0 1 2";
    CHECKF(load_str(c, MESH_FMT_AUTO, &m) == 0, "%s", g_err);
    CHECK(m.ntris == 1);
    mesh_free(&m);
    CHECK_FAILS(load_str("OFF\n353535235358 6 0\n-0.5 -0.5 0.5\n0.5 -0.5 0.5\n", MESH_FMT_AUTO,
                         &m),
                m, "line 2: header claims 353535235358 vertices");
    CHECK_FAILS(load_str("OFF\n3 4\n0.1 0.2 0.3\n0.2 0.3 0.4\n0.3 0.4 0.5\n0\n2\r20\n4\n",
                         MESH_FMT_OFF, &m),
                m, "line 6: face has 0 vertices");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 6: face lists 4 vertices but has only 3 indices");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", MESH_FMT_OFF, &m), m,
                "line 6: vertex index 3 out of range");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n", MESH_FMT_OFF, &m), m,
                "line 6: vertex index -1 out of range");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0 1e19\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 4: vertex coordinate exceeds");
    CHECK_FAILS(load_str("OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 4: vertex has 2 coordinates");
    CHECK_FAILS(load_str("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", MESH_FMT_OFF, &m), m,
                "line 6: unexpected end of file after 1 of 2 faces");
    CHECK_FAILS(load_str("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", MESH_FMT_OFF, &m), m,
                "line 2: the header declares 0 faces");
    CHECK_FAILS(load_str("OFF\nthree 1 0\n", MESH_FMT_OFF, &m), m, "line 2: malformed counts");
    CHECK_FAILS(load_str("OFF BINARY\n3 1 0\n", MESH_FMT_OFF, &m), m, "line 1: binary OFF");
    CHECK_FAILS(load_str("NOPE\n", MESH_FMT_OFF, &m), m, "line 1: not an OFF file");
}

/* ---- bad input, all formats ---------------------------------------------------------- */

static void test_obj_bad_input(void)
{
    mesh_t m;
    const char *v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    char buf[512];
    struct {
        const char *body, *want;
    } cases[] = {
        {"v 1 nan 0\nf 1 2 3\n", "line 4: vertex coordinate is NaN"},
        {"v 1 0 -inf\nf 1 2 3\n", "line 4: vertex coordinate is infinite"},
        {"v 1e999 0 0\nf 1 2 3\n", "line 4: vertex coordinate is infinite"},
        {"v 2e18 0 0\nf 1 2 3\n", "line 4: vertex coordinate exceeds"},
        {"v 1 2\nf 1 2 3\n", "line 4: vertex has 2 coordinates"},
        {"v 1 2 3.1+e2\n", "line 4: malformed number '3.1+e2'"},
        {"v 1 2 3.1-e2\n", "line 4: malformed number '3.1-e2'"},
        {"v 1 2 0x10\n", "line 4: malformed number '0x10'"},
        {"v 1 2 3 junk\n", "line 4: malformed number 'junk'"},
        {"f 1 2 4\n", "line 4: vertex index 4 out of range"},
        {"f 1 2 3\nf 3 99 1\nf 2 7 1\n", "line 5: vertex index 99 out of range"},
        {"f 1 0 2\n", "line 4: vertex index 0"},
        {"f 1 2 -4\n", "line 4: relative vertex index -4 refers before the first vertex"},
        {"f 1 2 99999999999999999999\n", "line 4: vertex index"},
        {"f 1 2\n", "line 4: face has 2 vertices"},
        {"f\n", "line 4: face has 0 vertices"},
        {"f 1 2 x\n", "line 4: malformed face index 'x'"},
        {"f 1 2 3x\n", "line 4: malformed face index '3x'"},
        {"f 1 2 3/1/1/1\n", "line 4: malformed face index"},
        {"l 1 2\np 1\n", "line 5: end of file and no faces"},
        {"\x01\x02\x03\n", "line 4: unexpected byte 0x01"},
        {"v\x80 1 2 3\n", "line 4: malformed statement"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(buf, sizeof buf, "%s%s", v3, cases[i].body);
        CHECK_FAILS(load_str(buf, MESH_FMT_OBJ, &m), m, cases[i].want);
        CHECK(load_str(buf, MESH_FMT_OBJ, &m) == BVH_EINVAL);
    }
    CHECK_FAILS(load_str("# nothing\n", MESH_FMT_OBJ, &m), m, "line 1: end of file and no faces");
    CHECK_FAILS(load_str("f 1 2 3\n", MESH_FMT_OBJ, &m), m,
                "line 1: vertex index 3 out of range (the file has 0 vertices)");
}

static void test_not_a_mesh(void)
{
    mesh_t m;
    unsigned char png[64] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H'};
    CHECK(mesh_detect(png, sizeof png) == MESH_FMT_AUTO);
    CHECK_FAILS(load(png, sizeof png, MESH_FMT_AUTO, &m), m, "byte 0: not a mesh");
    CHECK(strstr(g_err, "PNG"));
    CHECK_FAILS(load(png, sizeof png, MESH_FMT_OBJ, &m), m, "line 1: unexpected byte 0x89");
    CHECK(load(png, sizeof png, MESH_FMT_PLY, &m) != 0 && is_zeroed(&m));
    CHECK(load(png, sizeof png, MESH_FMT_STL, &m) != 0 && is_zeroed(&m));
    CHECK(load(png, sizeof png, MESH_FMT_OFF, &m) != 0 && is_zeroed(&m));
    /* UTF-16 text (big endian, with BOM) */
    const char *txt = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    unsigned char u16[128];
    size_t n = 0;
    u16[n++] = 0xfe;
    u16[n++] = 0xff;
    for (const char *p = txt; *p; p++) {
        u16[n++] = 0;
        u16[n++] = (unsigned char)*p;
    }
    CHECK(mesh_detect(u16, n) == MESH_FMT_AUTO);
    CHECK_FAILS(load(u16, n, MESH_FMT_AUTO, &m), m, "UTF-16");
    CHECK(load(u16, n, MESH_FMT_OBJ, &m) != 0 && strstr(g_err, "line 1"));
    CHECK(load(u16 + 2, n - 2, MESH_FMT_AUTO, &m) != 0 && strstr(g_err, "UTF-16"));
    /* random bytes, forced into every loader */
    uint64_t seed = 7;
    unsigned char junk[4096];
    for (int round = 0; round < 40; round++) {
        size_t len = 1 + test_rand(&seed) % sizeof junk;
        for (size_t i = 0; i < len; i++)
            junk[i] = (unsigned char)test_rand(&seed);
        for (int f = 0; f <= MESH_FMT_OFF; f++) {
            int rc = load(junk, len, (mesh_format)f, &m);
            CHECKF(rc != 0 && is_zeroed(&m) && g_err[0], "random bytes accepted as %d", f);
            CHECKF(strstr(g_err, "line") || strstr(g_err, "byte"), "%s", g_err);
        }
    }
    CHECK_FAILS(load("", 0, MESH_FMT_AUTO, &m), m, "byte 0: empty file");
    CHECK_FAILS(load("", 0, MESH_FMT_OBJ, &m), m, "empty");
    CHECK_FAILS(load_str("hello world\n", MESH_FMT_AUTO, &m), m, "byte 0: not a mesh");
}

/* Cuts and byte flips of valid files: never a crash, a hang or a leak; every
 * result is either a valid mesh or a clean failure with a located message. */
static void test_mutations(void)
{
    static const char *const texts[] = {
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 2/1 4/2 3/3\nf -1 -2 -3 -4\n",
        "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n1 1 1\n3 0 1 2\n4 0 1 3 2 255 0 0\n",
        ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
         "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
         "end_header\n0 0 0\n1 0 0\n0 1 0\n1 1 1\n3 0 1 2\n4 0 1 3 2\n"),
        ("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
         "vertex 0 1 0\nendloop\nendfacet\nendsolid s\n"),
    };
    bytes bins[2];
    make_ply_binary(&bins[0], 0);
    make_stl_binary(&bins[1], 2, "bin");
    uint64_t seed = 99;
    mesh_t m;
    for (int f = 0; f < 6; f++) {
        const unsigned char *src = f < 4 ? (const unsigned char *)texts[f] : bins[f - 4].b;
        size_t len = f < 4 ? strlen(texts[f]) : bins[f - 4].n;
        unsigned char *b = malloc(len);
        for (int round = 0; round < 300; round++) {
            memcpy(b, src, len);
            size_t n = len;
            if (round < 100) {
                n = (size_t)round * len / 100;
            } else {
                int flips = 1 + (int)(test_rand(&seed) % 4);
                for (int k = 0; k < flips; k++) {
                    size_t at = test_rand(&seed) % len;
                    uint64_t r = test_rand(&seed);
                    b[at] = (r & 1) ? (unsigned char)(r >> 8) : (unsigned char)"0 \n-.e9/#"[r % 9];
                }
            }
            int rc = load(b, n, MESH_FMT_AUTO, &m);
            if (rc == 0) {
                CHECKF(mesh_ok(&m), "format %d round %d: invalid mesh accepted", f, round);
                mesh_free(&m);
            } else {
                CHECKF(is_zeroed(&m), "format %d round %d: output not zeroed", f, round);
                CHECKF(strstr(g_err, "line") || strstr(g_err, "byte"),
                       "format %d round %d: message without a place: %s", f, round, g_err);
            }
        }
        free(b);
    }
    free(bins[0].b);
    free(bins[1].b);
}

/* ---- API -------------------------------------------------------------------------------- */

static void test_from_doubles(void)
{
    mesh_t m;
    char err[256];
    const double v[] = {1e9, 1e9, 1e9, 1e9 + 1, 1e9, 1e9, 1e9, 1e9 + 1, 1e9 + 0.5};
    const uint32_t idx[] = {0, 1, 2, 2, 2, 1};
    CHECKF(mesh_from_doubles(v, 3, idx, 2, &m, err, sizeof err) == 0, "%s", err);
    CHECK(m.nverts == 3 && m.ntris == 2 && m.degenerate == 1);
    CHECK(m.offset[0] == 1e9 + 0.5 && m.offset[2] == 1e9 + 0.25);
    CHECK(m.pos[3] == 0.5f && m.pos[8] == 0.25f);
    mesh_free(&m);
    const uint32_t bad[] = {0, 1, 3};
    CHECK(mesh_from_doubles(v, 3, bad, 1, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "triangle 0") && is_zeroed(&m));
    CHECK(mesh_from_doubles(v, 3, idx, 0, &m, err, sizeof err) == BVH_EINVAL);
    double vn[9];
    memcpy(vn, v, sizeof vn);
    vn[4] = NAN;
    CHECK(mesh_from_doubles(vn, 3, idx, 2, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "vertex 1") && strstr(err, "NaN") && is_zeroed(&m));
    vn[4] = -1e19;
    CHECK(mesh_from_doubles(vn, 3, idx, 2, &m, NULL, 0) == BVH_EINVAL);
}

static void test_format_names_and_detect(void)
{
    mesh_format f;
    CHECK(mesh_format_parse("OBJ", &f) == 0 && f == MESH_FMT_OBJ);
    CHECK(mesh_format_parse("ply", &f) == 0 && f == MESH_FMT_PLY);
    CHECK(mesh_format_parse("Stl", &f) == 0 && f == MESH_FMT_STL);
    CHECK(mesh_format_parse("off", &f) == 0 && f == MESH_FMT_OFF);
    CHECK(mesh_format_parse("auto", &f) == 0 && f == MESH_FMT_AUTO);
    CHECK(mesh_format_parse("gltf", &f) == -1 && mesh_format_parse(NULL, &f) == -1);
    CHECK(!strcmp(mesh_format_name(MESH_FMT_OBJ), "obj") &&
          !strcmp(mesh_format_name(MESH_FMT_OFF), "off"));
    CHECK(mesh_detect("# c\n\nv 1 2 3\n", 13) == MESH_FMT_OBJ);
    CHECK(mesh_detect("\xEF\xBB\xBFo x\nv 1 2 3\n", 17) == MESH_FMT_OBJ);
    CHECK(mesh_detect("ply\nformat", 10) == MESH_FMT_PLY);
    CHECK(mesh_detect("STOFF\n", 6) == MESH_FMT_OFF);
    CHECK(mesh_detect("OFFX\n", 5) == MESH_FMT_AUTO);
    CHECK(mesh_detect("", 0) == MESH_FMT_AUTO);
    /* the override wins over detection */
    mesh_t m;
    const char *s = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    CHECK(load_str(s, MESH_FMT_OBJ, &m) != 0 && strstr(g_err, "line 2: unexpected byte 0x33"));
    CHECK(load_str(s, MESH_FMT_OFF, &m) == 0);
    mesh_free(&m);
}

/* Writes len bytes of s to a new file from the mkstemp template path (the
 * caller unlinks it), then loads it from the file into *a and from memory into
 * *b. Returns 0, or -1 with a message in err (nothing to free then). */
static int load_file_and_memory(const char *s, size_t len, char *path, mesh_t *a, mesh_t *b,
                                char *err, size_t errlen)
{
    int fd = mkstemp(path);
    if (fd < 0)
        return snprintf(err, errlen, "mkstemp failed"), -1;
    ssize_t w = write(fd, s, len);
    close(fd);
    if (w != (ssize_t)len)
        return snprintf(err, errlen, "short write"), -1;
    if (mesh_load_file(path, MESH_FMT_AUTO, NULL, a, err, errlen))
        return -1;
    if (mesh_load_memory(s, len, MESH_FMT_AUTO, NULL, b, err, errlen)) {
        mesh_free(a);
        return -1;
    }
    return 0;
}

static void test_load_file(void)
{
    char path[] = "/tmp/test_mesh_XXXXXX";
    int fd = mkstemp(path);
    CHECK(fd >= 0);
    const char *s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3";
    CHECK(write(fd, s, strlen(s)) == (ssize_t)strlen(s));
    close(fd);
    mesh_t m;
    char err[256];
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s", err);
    CHECK(m.ntris == 1);
    mesh_free(&m);
    fd = open(path, O_WRONLY | O_TRUNC);
    close(fd);
    CHECK(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EINVAL);
    CHECK(strstr(err, "empty") && is_zeroed(&m));
    unlink(path);
    CHECK(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EIO);
    CHECK(strstr(err, path) && is_zeroed(&m));
    CHECK(mesh_load_file("/tmp", MESH_FMT_AUTO, NULL, &m, err, sizeof err) == BVH_EIO);
}

/* Files larger than the loaders' 8 MiB blocks, through mesh_load_file (file
 * mapping, pages dropped behind the parser) and mesh_load_memory: identical. */
static int same_mesh(const mesh_t *a, const mesh_t *b)
{
    return a->nverts == b->nverts && a->ntris == b->ntris && a->degenerate == b->degenerate &&
           !memcmp(a->offset, b->offset, sizeof a->offset) &&
           !memcmp(a->pos, b->pos, 12 * (size_t)a->nverts) &&
           !memcmp(a->idx, b->idx, 12 * (size_t)a->ntris);
}

static void test_large_files(void)
{
    const uint32_t nv = 300000, nt = 300000; /* 14 MB of OBJ, 11 MB of PLY */
    size_t cap = (size_t)nv * 40 + (size_t)nt * 40;
    char *s = malloc(cap);
    size_t len = 0;
    uint64_t seed = 5;
    for (uint32_t i = 0; i < nv; i++)
        len += (size_t)snprintf(s + len, cap - len, "v %.6f %.4f %u\n", 1e5 + i * 0.001,
                                (double)(test_rand(&seed) % 100000) / 1e4, i % 1000);
    for (uint32_t t = 0; t < nt; t++)
        len += (size_t)snprintf(s + len, cap - len, "f %u %u %u\n", t + 1, (t + 1) % nv + 1,
                                (t + 7) % nv + 1);
    char path[] = "/tmp/test_mesh_big_XXXXXX";
    mesh_t a, b;
    char err[256];
    CHECKF(load_file_and_memory(s, len, path, &a, &b, err, sizeof err) == 0, "%s", err);
    CHECK(a.nverts == nv && a.ntris == nt && same_mesh(&a, &b));
    /* the same mesh as binary PLY (big endian, doubles) */
    bytes w = {0};
    w.be = 1;
    char hdr[256];
    snprintf(hdr, sizeof hdr,
             "ply\nformat binary_big_endian 1.0\nelement vertex %u\nproperty double x\n"
             "property double y\nproperty double z\nelement face %u\n"
             "property list uchar uint vertex_indices\nend_header\n",
             nv, nt);
    put_str(&w, hdr);
    const char *p = s;
    for (uint32_t i = 0; i < nv; i++) {
        char *e;
        double x = strtod(p + 2, &e), y = strtod(e, &e), z = strtod(e, &e);
        put_f64(&w, x);
        put_f64(&w, y);
        put_f64(&w, z);
        p = e + 1;
    }
    for (uint32_t t = 0; t < nt; t++) {
        put_uint(&w, 3, 1);
        for (int k = 0; k < 3; k++)
            put_uint(&w, a.idx[3 * (size_t)t + k], 4);
    }
    int fd = open(path, O_WRONLY | O_TRUNC);
    CHECK(fd >= 0 && write(fd, w.b, w.n) == (ssize_t)w.n);
    close(fd);
    mesh_t c;
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &c, err, sizeof err) == 0, "%s", err);
    CHECK(same_mesh(&a, &c));
    mesh_free(&c);
    unlink(path);
    free(w.b);
    mesh_free(&a);
    mesh_free(&b);
    free(s);
}

/* The rule that lets a mapped loader drop the parsed file pages only when its
 * budget (file + 1.5x the mesh) needs it: exact at its edges; and an ASCII
 * STL file that drops (checked every 64 KiB) gives the mesh of
 * mesh_load_memory, bit for bit. */
static void test_drop_budget(void)
{
    mesh_acc a;
    memset(&a, 0, sizeof a);
    a.nv = a.nt = a.vcap = a.tcap = 1000;
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK - 1));
    CHECK(mesh_acc_drop_due(&a, 1, MESH_DROP_SLACK));
    a.nv = 1100; /* 100 vertices more than triangles: 600 bytes over 1.5x */
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + 600));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + 599));
    a.nv = 1000;
    a.vcap = (((size_t)4 << 20) + 23) / 24; /* advised huge: up to a 2 MiB page unused */
    CHECK(!mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + ((size_t)2 << 20)));
    CHECK(mesh_acc_drop_due(&a, 0, MESH_DROP_SLACK + ((size_t)2 << 20) - 1));

    const uint32_t nf = 3000; /* ~330 KB of ASCII STL, one facet a pentagon */
    size_t cap = (size_t)nf * 400 + 64;
    char *s = malloc(cap);
    size_t len = (size_t)snprintf(s, cap, "solid t\n");
    uint64_t seed = 11;
    for (uint32_t f = 0; f < nf; f++) {
        len += (size_t)snprintf(s + len, cap - len, "facet normal 0 0 1\n outer loop\n");
        for (int k = 0; k < (f == 1234 ? 5 : 3); k++)
            len += (size_t)snprintf(s + len, cap - len, "  vertex %.7g %.7g %.7g\n",
                                    (double)(test_rand(&seed) % 100000) / 7e2,
                                    (double)(test_rand(&seed) % 100000) / 9e2, f * 0.01);
        len += (size_t)snprintf(s + len, cap - len, " endloop\nendfacet\n");
    }
    len += (size_t)snprintf(s + len, cap - len, "endsolid t");
    char path[] = "/tmp/test_mesh_drop_XXXXXX";
    mesh_t m1, m2;
    char err[256];
    CHECKF(load_file_and_memory(s, len, path, &m1, &m2, err, sizeof err) == 0, "%s", err);
    CHECK(m1.ntris == nf + 2 && same_mesh(&m1, &m2) && !memcmp(m1.lo, m2.lo, sizeof m1.lo) &&
          !memcmp(m1.hi, m2.hi, sizeof m1.hi));
    mesh_free(&m1);
    mesh_free(&m2);
    unlink(path);
    free(s);
}

/* OBJ files are streamed (mesh_load_obj_fd: blocks of whole lines, a partial
 * line carried over, a line longer than the block grows the buffer, a missing
 * final '\n' added) and the arrays are reserved and prepared by obj_room. For
 * every block size, including 1, the text's own length and one off it, and
 * for a size hint that forces the arrays to grow: the same return code,
 * message and mesh, bit for bit, as mesh_load_memory on the same bytes. */
static char g_spath[64];

static int stream_same(const char *buf, size_t len, size_t block, uint64_t hint,
                       const mesh_limits *lim, char *why, size_t whylen)
{
    int fd = open(g_spath, O_RDWR | O_TRUNC);
    if (fd < 0 || (len && write(fd, buf, len) != (ssize_t)len) || lseek(fd, 0, SEEK_SET) != 0) {
        snprintf(why, whylen, "cannot write %s", g_spath);
        if (fd >= 0)
            close(fd);
        return 0;
    }
    mesh_t a, b;
    char ea[sizeof g_err] = "", eb[sizeof g_err] = "";
    memset(&a, 0x5a, sizeof a);
    int ra = mesh_load_obj_fd(fd, hint, block, lim, &a, ea, sizeof ea);
    close(fd);
    int rb = load_lim(buf, len, MESH_FMT_OBJ, lim, &b);
    snprintf(eb, sizeof eb, "%s", g_err);
    int ok = ra == rb && strcmp(ea, eb) == 0;
    if (ok && ra == 0)
        ok = same_mesh(&a, &b) && !memcmp(a.lo, b.lo, sizeof a.lo) &&
             !memcmp(a.hi, b.hi, sizeof a.hi);
    else if (ok)
        ok = is_zeroed(&a);
    if (!ok)
        snprintf(why, whylen, "block %zu hint %llu: stream %d '%s' vs memory %d '%s'", block,
                 (unsigned long long)hint, ra, ea, rb, eb);
    if (ra == 0)
        mesh_free(&a);
    if (rb == 0)
        mesh_free(&b);
    return ok;
}

static void test_obj_stream(void)
{
    snprintf(g_spath, sizeof g_spath, "/tmp/test_mesh_stream_XXXXXX");
    int fd = mkstemp(g_spath);
    CHECK(fd >= 0);
    close(fd);
#define T(lit) {lit, sizeof lit - 1}
    static const struct {
        const char *t;
        size_t len;
    } texts[] = {
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3"),
        T("\xEF\xBB\xBFv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
        T("v 0 0 0\r\nv 1 0 0\r\n\r\nv 0 1 0 \r\nf 1 2 3\r\n"),
        T("# a comment line that is longer than the small blocks\n\n\nv 1e3 -2.5 .5\n"
          "v 1 2 3 1\nv 4 5 6 0.1 0.2 0.3\nv 7 8 9\nvt 0 0\nvn 0 0 1\ng x\n"
          "f 1/1/1 2/2/2 3//3 4\nf -1 -2 -3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nv 2 1 0\nf 1 2 3 4 5 1 2 3 4 5\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5e\nf 1 2 3\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        T("v 0 0 0\nv 1 0\x00 0\nv 0 1 0\nf 1 2 3\n"),
        T("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0"),
        T("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        T("\n"),
        T("v"),
        T("\xEF\xBB\xBF"),
        T("\xEF\xBB\xBF\n"),
        T("\xEF\xBB\xBFv"),
    };
#undef T
    char why[1200];
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
        const char *t = texts[i].t;
        size_t len = texts[i].len; /* one holds a NUL */
        size_t blocks[] = {1, 2, 3, 7, 8, 9, 16, 17, 63, 64, 65, len - 1, len, len + 1, 0}; /* 0: default */
        for (size_t k = 0; k < sizeof blocks / sizeof blocks[0]; k++) {
            CHECKF(stream_same(t, len, blocks[k], len, NULL, why, sizeof why), "text %zu: %s", i,
                   why);
            CHECKF(stream_same(t, len, blocks[k], 0, NULL, why, sizeof why), "text %zu: %s", i,
                   why);
        }
    }
    /* a mid-size text: the arrays' windows and reservation growth (size hint
     * 0), limits at the exact counts, and random edits */
    size_t cap = 200000, len = 0;
    char *s = malloc(cap);
    uint64_t seed = 17;
    const uint32_t nv = 2000, nt = 3000;
    for (uint32_t i = 0; i < nv; i++)
        len += (size_t)snprintf(s + len, cap - len, "v %.7f %u -%.3f\n", test_randf(&seed), i,
                                test_randf(&seed) * 1e3);
    for (uint32_t t = 0; t < nt; t++)
        len += (size_t)snprintf(s + len, cap - len, "f %u %u/%u %u\n", t % nv + 1,
                                (t * 7) % nv + 1, t, (t * 13 + 1) % nv + 1);
    const size_t mid_blocks[] = {0, 100, 4096, len - 1, len, len + 1};
    for (size_t k = 0; k < sizeof mid_blocks / sizeof mid_blocks[0]; k++) {
        CHECKF(stream_same(s, len, mid_blocks[k], len, NULL, why, sizeof why), "%s", why);
        CHECKF(stream_same(s, len, mid_blocks[k], 0, NULL, why, sizeof why), "%s", why);
    }
    const mesh_limits lims[] = {{nt, nv}, {nt - 1, 0}, {0, nv - 1}, {1, 1}, {256, 256}, {257, 0}};
    for (size_t k = 0; k < sizeof lims / sizeof lims[0]; k++)
        CHECKF(stream_same(s, len, 512, k & 1 ? 0 : len, &lims[k], why, sizeof why),
               "limits %zu: %s", k, why);
    char *b = malloc(len);
    for (int round = 0; round < 200; round++) {
        memcpy(b, s, len);
        size_t n = round < 20 ? (size_t)(round + 1) * len / 21 : len; /* never empty */
        int flips = 1 + (int)(test_rand(&seed) % 4);
        for (int k = 0; round >= 20 && k < flips; k++) {
            size_t at = test_rand(&seed) % len;
            uint64_t r = test_rand(&seed);
            b[at] = (r & 1) ? (char)(r >> 8) : "0 \n-.e9/#\r"[r % 10];
        }
        size_t block = 1 + (size_t)(test_rand(&seed) % 300);
        CHECKF(stream_same(b, n, block, round & 1 ? 0 : n, NULL, why, sizeof why), "round %d: %s",
               round, why);
    }
    free(b);
    free(s);
    /* 4 MB of triangles over few vertices: the triangle array earns large
     * pages part way (obj_huge_ok), in both paths */
    cap = (size_t)5 << 20;
    s = malloc(cap);
    len = (size_t)snprintf(s, cap, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\n");
    while (len + 32 < ((size_t)4 << 20))
        len += (size_t)snprintf(s + len, cap - len, "f %u %u %u\n",
                                (unsigned)(test_rand(&seed) % 4) + 1,
                                (unsigned)(test_rand(&seed) % 4) + 1, 4u);
    CHECKF(stream_same(s, len, 0, len, NULL, why, sizeof why), "%s", why);
    free(s);
    unlink(g_spath);
    /* a descriptor that cannot be read: BVH_EIO with the reason */
    fd = open("/tmp", O_RDONLY);
    CHECK(fd >= 0);
    mesh_t m;
    char err[256];
    memset(&m, 0x5a, sizeof m);
    CHECK(mesh_load_obj_fd(fd, 0, 0, NULL, &m, err, sizeof err) == BVH_EIO);
    close(fd);
    CHECKF(strstr(err, "line 1: read error") && is_zeroed(&m), "%s", err);
}

static int load_path(const char *path, mesh_t *m)
{
    memset(m, 0x5a, sizeof *m);
    g_err[0] = 0;
    return mesh_load_file(path, MESH_FMT_AUTO, NULL, m, g_err, sizeof g_err);
}

/* The small files in tests/fixtures/mesh (run from the repository root). */
static void test_fixtures(void)
{
    const char *dir = "tests/fixtures/mesh";
    if (access(dir, R_OK) != 0)
        SKIP("tests/fixtures/mesh not found (run from the repository root)");
    struct {
        const char *file;
        uint32_t ntris; /* 0: must fail */
        const char *want;
    } fx[] = {
        {"cube.obj", 12, NULL},
        {"cube.off", 12, NULL},
        {"cube.ply", 12, NULL},
        {"tri.stl", 2, NULL},
        {"bad_nan.obj", 0, "line 3: vertex coordinate is NaN"},
        {"bad_index0.obj", 0, "line 4: vertex index 0"},
        {"bad_index_range.obj", 0, "line 5: vertex index 9 out of range"},
        {"bad_number.obj", 0, "line 3: malformed number '3.1+e2'"},
        {"bad_two_vertices.obj", 0, "line 4: face has 2 vertices"},
        {"bad_no_faces.obj", 0, "line 5: end of file and no faces"},
        {"bad_bomb.off", 0, "line 2: header claims 353535235358 vertices"},
        {"bad_lying_face.off", 0, "line 6: face lists 4 vertices but has only 3"},
        {"bad_inf.ply", 0, "line 12: vertex coordinate is infinite"},
        {"bad_facet.stl", 0, "line 6: facet has 2 vertices"},
        {"bad_png.obj", 0, "byte 0: not a mesh"},
    };
    for (size_t i = 0; i < sizeof fx / sizeof fx[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, "%s/%s", dir, fx[i].file);
        mesh_t m;
        int rc = load_path(path, &m);
        if (fx[i].ntris) {
            CHECKF(rc == 0, "%s: %s", fx[i].file, g_err);
            CHECKF(m.ntris == fx[i].ntris && mesh_ok(&m) && m.degenerate == 0, "%s: %u",
                   fx[i].file, m.ntris);
            CHECKF(m.lo[0] == 0 && m.hi[1] == 1 && m.offset[0] == 0.5, "%s: bounds", fx[i].file);
            mesh_free(&m);
        } else {
            CHECKF(rc != 0 && is_zeroed(&m), "%s accepted", fx[i].file);
            CHECKF(strstr(g_err, fx[i].want), "%s: '%s' lacks '%s'", fx[i].file, g_err,
                   fx[i].want);
        }
    }
}

/* ---- optional corpora ------------------------------------------------------------------- */

#define ASSIMP "/usr/share/assimp/models"


static void test_assimp_invalid(void)
{
    if (access(ASSIMP "/invalid", R_OK) != 0)
        SKIP("assimp-testmodels not installed");
    struct {
        const char *file, *want;
    } bad[] = {
        {"invalid/malformed.obj", "line 28: vertex index 0"},
        {"invalid/malformed2.obj", "line 23: face has 0 vertices"},
        {"invalid/OutOfMemory.off", "line 2: header claims 353535235358 vertices"},
        {"OFF/invalid.off", "line 6: face has 0 vertices"},
        {"invalid/empty.obj", "empty file"},
        {"invalid/empty.off", "empty file"},
        {"invalid/empty.ply", "empty file"},
        {"OBJ/number_formats.obj", "line 11: malformed number '3.1+e2'"},
        {"OBJ/testpoints.obj", "no faces"},
        {"OBJ/testline.obj", "no faces"},
        {"OBJ/box_UTF16BE.obj", "UTF-16"},
        {"PLY/points.ply", "no faces"},
    };
    mesh_t m;
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, ASSIMP "/%s", bad[i].file);
        if (access(path, R_OK) != 0)
            continue;
        int rc = load_path(path, &m);
        CHECKF(rc != 0 && is_zeroed(&m), "%s accepted", bad[i].file);
        CHECKF(strstr(g_err, bad[i].want), "%s: '%s' lacks '%s'", bad[i].file, g_err,
               bad[i].want);
    }
}

static void test_assimp_good(void)
{
    if (access(ASSIMP, R_OK) != 0)
        SKIP("assimp-testmodels not installed");
    struct {
        const char *file;
        uint32_t ntris;
    } good[] = {
        {"OBJ/box_longline.obj", 0},  {"OBJ/box_without_lineending.obj", 0},
        {"OBJ/box.obj", 12},          {"OBJ/concave_polygon.obj", 0},
        {"OBJ/spider.obj", 0},        {"PLY/cube.ply", 12},
        {"PLY/cube_binary.ply", 12},  {"PLY/Wuson.ply", 0},
        {"PLY/float-color.ply", 1},   {"STL/Spider_ascii.stl", 0},
        {"STL/Spider_binary.stl", 0}, {"STL/triangle_with_two_solids.stl", 2},
        {"STL/triangle_with_empty_solid.stl", 1}, {"STL/3DSMaxExport.STL", 0},
        {"OFF/Cube.off", 12},         {"OFF/Wuson.off", 0},
    };
    mesh_t m;
    uint32_t spider[2] = {0, 0};
    for (size_t i = 0; i < sizeof good / sizeof good[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, ASSIMP "/%s", good[i].file);
        if (access(path, R_OK) != 0)
            continue;
        CHECKF(load_path(path, &m) == 0, "%s: %s", good[i].file, g_err);
        CHECKF(mesh_ok(&m), "%s", good[i].file);
        CHECKF(!good[i].ntris || m.ntris == good[i].ntris, "%s: %u triangles", good[i].file,
               m.ntris);
        if (strstr(good[i].file, "Spider_"))
            spider[strstr(good[i].file, "binary") != NULL] = m.ntris;
        mesh_free(&m);
    }
    CHECKF(spider[0] == spider[1], "spider ascii %u vs binary %u", spider[0], spider[1]);
}

static void test_scenes(void)
{
    /* counts from ../shared/scenes/README.md; zero-area triangles as float32
     * for the real scenes (written at float32 precision, so the mesh frame
     * gives the same count); -1: checked separately */
    struct {
        const char *name;
        uint32_t ntris, nverts;
        int degenerate;
    } sc[] = {
        {"bunny.obj", 3674, 1839, 0},
        {"armadillo.obj", 52000, 26002, 0},
        {"refined_elephant.obj", 88928, 44460, 0},
        {"fandisk_large.obj", 31682, 15843, 0},
        {"oa_thor.obj", 42063, 24305, 285},
        {"oacmpctf3.obj", 58761, 35737, 156},
        {"cyberparcour01.obj", 49200, 28466, 0},
        {"ons_reborn.obj", 125101, 111350, 55},
        {"city_composite.obj", 931286, 464259, 0},
        {"hard_far_offset.obj", 37392, 38712, -1},
        {"hard_degenerate_mix.obj", 32000, 30201, -1},
        {"hard_diagonal_slivers.obj", 20000, 60000, 0},
        {"hard_coplanar_z0.obj", 26000, 28201, 0},
        {"hard_duplicate_10k.obj", 11050, 3153, 0},
        {"hard_multiscale.obj", 12012, 36036, -1},
    };
    int found = 0;
    for (size_t i = 0; i < sizeof sc / sizeof sc[0]; i++) {
        const char *path = test_scene(sc[i].name);
        if (!path)
            continue;
        found++;
        mesh_t m;
        char err[256];
        CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s: %s",
               sc[i].name, err);
        CHECKF(m.ntris == sc[i].ntris && m.nverts == sc[i].nverts, "%s: %u tris %u verts",
               sc[i].name, m.ntris, m.nverts);
        CHECK(mesh_ok(&m));
        if (!strcmp(sc[i].name, "hard_far_offset.obj")) {
            CHECK(fabs(m.offset[0] - 1e7) < 200 && fabs(m.offset[1] + 1e7) < 200);
            /* as float32 in the input frame 25671 collapse; the mesh frame keeps them */
            CHECKF(m.degenerate < 100, "far offset: %u degenerate", m.degenerate);
        }
        /* 11000 exactly zero-area, up to 596 more needles collapse in float */
        if (!strcmp(sc[i].name, "hard_degenerate_mix.obj"))
            CHECKF(m.degenerate >= 11000 && m.degenerate <= 11596, "%u", m.degenerate);
        if (!strcmp(sc[i].name, "hard_multiscale.obj"))
            CHECKF(m.degenerate < 3000, "%u", m.degenerate); /* the 3000 dust ones at most */
        if (sc[i].degenerate >= 0)
            CHECKF(m.degenerate == (uint32_t)sc[i].degenerate, "%s: %u degenerate", sc[i].name,
                   m.degenerate);
        mesh_free(&m);
    }
    if (!found)
        SKIP("no scenes in ../shared/scenes");
}

static const test_case cases[] = {
    {"obj_basic", test_obj_basic},
    {"obj_index_forms", test_obj_index_forms},
    {"obj_negative_indices", test_obj_negative_indices},
    {"obj_polygon_fan", test_obj_polygon_fan},
    {"obj_crlf_and_no_final_newline", test_obj_crlf_and_no_final_newline},
    {"obj_long_lines", test_obj_long_lines},
    {"obj_ignored_statements", test_obj_ignored_statements},
    {"obj_number_formats", test_obj_number_formats},
    {"parse_num_exact", test_parse_num_exact},
    {"obj_far_offset_precision", test_obj_far_offset_precision},
    {"degenerate_counting", test_degenerate_counting},
    {"limits", test_limits},
    {"ply_ascii", test_ply_ascii},
    {"ply_binary_both_endians", test_ply_binary_both_endians},
    {"ply_bad", test_ply_bad},
    {"stl_ascii", test_stl_ascii},
    {"stl_binary", test_stl_binary},
    {"off", test_off},
    {"obj_bad_input", test_obj_bad_input},
    {"not_a_mesh", test_not_a_mesh},
    {"mutations", test_mutations},
    {"from_doubles", test_from_doubles},
    {"format_names_and_detect", test_format_names_and_detect},
    {"load_file", test_load_file},
    {"large_files", test_large_files},
    {"drop_budget", test_drop_budget},
    {"obj_stream", test_obj_stream},
    {"fixtures", test_fixtures},
    {"assimp_invalid", test_assimp_invalid},
    {"assimp_good", test_assimp_good},
    {"scenes", test_scenes},
    {NULL, NULL},
};

TEST_MAIN(cases)
