/* test_gen.c - the scene generators: counts, determinism, closed surfaces,
 * the properties each hard kind promises, OBJ output and conversion. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "err.h"
#include "gen.h"
#include "mesh.h"
#include "testlib.h"

static const char *const kinds[] = {"sphere", "cube",     "grid",       "soup",
                                    "far_offset", "degenerate_mix", "slivers", "coplanar",
                                    "duplicates", "multiscale", "room"};
#define NKINDS (sizeof kinds / sizeof kinds[0])

static int mesh_sane(const gen_mesh *g)
{
    for (size_t i = 0; i < 3 * (size_t)g->nverts; i++)
        if (!isfinite(g->v[i]))
            return 0;
    for (size_t i = 0; i < 3 * (size_t)g->ntris; i++)
        if (g->idx[i] >= g->nverts)
            return 0;
    return 1;
}

static void test_counts(void)
{
    static const uint32_t want[] = {1, 2, 10, 100, 777, 5000, 32000};
    char err[256];
    for (size_t k = 0; k < NKINDS; k++)
        for (size_t w = 0; w < sizeof want / sizeof want[0]; w++) {
            gen_mesh g;
            int rc = gen_scene(kinds[k], want[w], 1, &g, err, sizeof err);
            CHECKF(rc == 0, "%s %u: %s", kinds[k], want[w], err);
            CHECKF(mesh_sane(&g), "%s %u: bad index or coordinate", kinds[k], want[w]);
            double dev = fabs((double)g.ntris - want[w]);
            /* Structured kinds round to a grid; small counts round coarsely. */
            /* a room has at least its hull and 18 twelve-triangle objects,
             * each rounded to its own grid */
            CHECKF(dev <= 0.1 * want[w] + 12 ||
                       (!strcmp(kinds[k], "room") && g.ntris >= 264 && dev <= 0.25 * want[w] + 264),
                   "%s: asked %u, got %u", kinds[k], want[w], g.ntris);
            if (!strcmp(kinds[k], "soup") || !strcmp(kinds[k], "slivers") ||
                !strcmp(kinds[k], "multiscale") || !strcmp(kinds[k], "duplicates"))
                CHECKF(g.ntris == want[w], "%s: asked %u, got %u", kinds[k], want[w], g.ntris);
            if (want[w] >= 100 && strcmp(kinds[k], "sphere") && strcmp(kinds[k], "cube") &&
                strcmp(kinds[k], "grid") && strcmp(kinds[k], "degenerate_mix") &&
                strcmp(kinds[k], "room"))
                CHECKF(g.ntris == want[w], "%s: asked %u, got %u", kinds[k], want[w], g.ntris);
            gen_free(&g);
        }
}

static int same_mesh(const gen_mesh *a, const gen_mesh *b)
{
    return a->nverts == b->nverts && a->ntris == b->ntris &&
           memcmp(a->v, b->v, 3 * sizeof(double) * a->nverts) == 0 &&
           memcmp(a->idx, b->idx, 3 * sizeof(uint32_t) * a->ntris) == 0;
}

static void test_deterministic(void)
{
    char err[256];
    for (size_t k = 0; k < NKINDS; k++) {
        gen_mesh a, b, c;
        CHECK(gen_scene(kinds[k], 3000, 42, &a, err, sizeof err) == 0);
        CHECK(gen_scene(kinds[k], 3000, 42, &b, err, sizeof err) == 0);
        CHECK(gen_scene(kinds[k], 3000, 43, &c, err, sizeof err) == 0);
        CHECKF(same_mesh(&a, &b), "%s: not deterministic", kinds[k]);
        CHECKF(!same_mesh(&a, &c), "%s: seed has no effect", kinds[k]);
        gen_free(&a);
        gen_free(&b);
        gen_free(&c);
    }
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

/* Closed and consistently wound: every directed edge occurs exactly once
 * and its reverse exactly once (so every undirected edge is shared by
 * exactly two triangles, traversed in opposite directions). */
static const char *closed_check(const gen_mesh *g)
{
    size_t ne = 3 * (size_t)g->ntris;
    uint64_t *e = malloc(ne * sizeof *e);
    if (!e)
        return "out of memory";
    for (uint32_t t = 0; t < g->ntris; t++)
        for (int k = 0; k < 3; k++) {
            uint64_t a = g->idx[3 * (size_t)t + k], b = g->idx[3 * (size_t)t + (k + 1) % 3];
            if (a == b) {
                free(e);
                return "repeated index";
            }
            e[3 * (size_t)t + k] = a << 32 | b;
        }
    qsort(e, ne, sizeof *e, cmp_u64);
    const char *why = NULL;
    for (size_t i = 0; i < ne && !why; i++) {
        if (i + 1 < ne && e[i] == e[i + 1])
            why = "directed edge used twice (inconsistent winding or non-manifold)";
        uint64_t rev = (e[i] & 0xffffffffu) << 32 | e[i] >> 32;
        if (!bsearch(&rev, e, ne, sizeof *e, cmp_u64))
            why = "edge without a partner (open boundary)";
    }
    free(e);
    return why;
}

/* Signed volume (divergence theorem); > 0 when the winding faces outward. */
static double signed_volume(const gen_mesh *g)
{
    double vol = 0;
    for (uint32_t t = 0; t < g->ntris; t++) {
        const double *a = g->v + 3 * (size_t)g->idx[3 * (size_t)t],
                     *b = g->v + 3 * (size_t)g->idx[3 * (size_t)t + 1],
                     *c = g->v + 3 * (size_t)g->idx[3 * (size_t)t + 2];
        vol += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
               a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return vol / 6.0;
}

static void test_closed(void)
{
    static const uint32_t want[] = {1, 12, 50, 1000, 20000};
    char err[256];
    for (int sphere = 0; sphere < 2; sphere++)
        for (size_t w = 0; w < sizeof want / sizeof want[0]; w++) {
            gen_mesh g;
            const char *kind = sphere ? "sphere" : "cube";
            CHECK(gen_scene(kind, want[w], 9, &g, err, sizeof err) == 0);
            const char *why = closed_check(&g);
            CHECKF(!why, "%s %u: %s", kind, want[w], why);
            /* Euler: V - E + F = 2 for a closed genus-0 surface, E = 3F/2. */
            CHECKF((int64_t)g.nverts - 3 * (int64_t)g.ntris / 2 + g.ntris == 2, "%s: Euler", kind);
            double vol = signed_volume(&g);
            if (sphere) {
                CHECKF(vol > 0 && vol <= 4.0 / 3.0 * M_PI + 1e-9, "sphere volume %g", vol);
                for (uint32_t i = 0; i < g.nverts; i++) {
                    const double *p = g.v + 3 * (size_t)i;
                    CHECK(fabs(sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) - 1.0) < 1e-12);
                }
                if (want[w] >= 1000) /* inscribed: the deficit shrinks as 1/n^2 */
                    CHECKF(vol > (want[w] >= 20000 ? 0.998 : 0.98) * 4.0 / 3.0 * M_PI,
                           "sphere volume %g", vol);
            } else {
                CHECKF(fabs(vol - 8.0) < 1e-9, "cube volume %g", vol);
            }
            mesh_t m;
            CHECKF(gen_to_mesh(&g, &m, err, sizeof err) == 0, "%s", err);
            CHECK(m.degenerate == 0);
            mesh_free(&m);
            gen_free(&g);
        }
}

/* Exact zero area in double: valid here because the generator's coordinates
 * are multiples of 2^-15 below 64 in magnitude (products and sums exact). */
static int zero_area_exact(const gen_mesh *g, uint32_t t)
{
    const uint32_t *i = g->idx + 3 * (size_t)t;
    const double *a = g->v + 3 * (size_t)i[0], *b = g->v + 3 * (size_t)i[1],
                 *c = g->v + 3 * (size_t)i[2];
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = b[k] - a[k];
        e2[k] = c[k] - a[k];
    }
    return e1[1] * e2[2] - e1[2] * e2[1] == 0 && e1[2] * e2[0] - e1[0] * e2[2] == 0 &&
           e1[0] * e2[1] - e1[1] * e2[0] == 0;
}

static void test_degenerate_mix(void)
{
    static const uint32_t want[] = {32000, 5000, 100};
    char err[256];
    for (size_t w = 0; w < sizeof want / sizeof want[0]; w++) {
        gen_mesh g;
        CHECK(gen_scene("degenerate_mix", want[w], 3, &g, err, sizeof err) == 0);
        uint32_t expect = (uint32_t)floor(want[w] * 11.0 / 32.0 + 0.5), exact = 0;
        for (uint32_t t = 0; t < g.ntris; t++) {
            for (int k = 0; k < 3; k++) {
                const double *p = g.v + 3 * (size_t)g.idx[3 * (size_t)t + k];
                for (int c = 0; c < 3; c++)
                    CHECK(fabs(p[c]) < 64 && p[c] * 32768 == floor(p[c] * 32768));
            }
            exact += (uint32_t)zero_area_exact(&g, t);
        }
        CHECKF(exact == expect, "%u: %u zero-area triangles, expected %u", want[w], exact, expect);
        mesh_t m;
        CHECKF(gen_to_mesh(&g, &m, err, sizeof err) == 0, "%s", err);
        CHECKF(m.degenerate == expect, "%u: mesh.degenerate %u, expected %u", want[w],
               m.degenerate, expect);
        if (want[w] == 32000)
            CHECK(g.ntris == 32000 && m.degenerate == 11000);
        mesh_free(&m);
        gen_free(&g);
    }
}

static void test_far_offset(void)
{
    char err[256];
    gen_mesh g;
    CHECK(gen_scene("far_offset", 20000, 5, &g, err, sizeof err) == 0);
    static const double off[3] = {1e7, -1e7, 1e7};
    for (uint32_t i = 0; i < g.nverts; i++)
        for (int k = 0; k < 3; k++) {
            double x = g.v[3 * (size_t)i + k];
            CHECKF(fabs(x - off[k]) <= 101, "vertex %u: %.17g", i, x);
            CHECK(fabs(x) > 0.99e7);
        }
    mesh_t m;
    CHECKF(gen_to_mesh(&g, &m, err, sizeof err) == 0, "%s", err);
    for (int k = 0; k < 3; k++)
        CHECKF(fabs(m.offset[k] - off[k]) < 100, "offset %d: %g", k, m.offset[k]);
    /* In the mesh frame the small triangles survive as float. */
    CHECKF(m.degenerate < g.ntris / 100, "%u degenerate", m.degenerate);
    mesh_free(&m);
    gen_free(&g);
}

static void test_hard_shapes(void)
{
    char err[256];
    gen_mesh g;
    /* coplanar: every z is exactly 0. */
    CHECK(gen_scene("coplanar", 10000, 1, &g, err, sizeof err) == 0);
    for (uint32_t i = 0; i < g.nverts; i++)
        CHECK(g.v[3 * (size_t)i + 2] == 0.0);
    gen_free(&g);
    /* duplicates: ~90 % are the same indices, T2 copies share coordinates. */
    CHECK(gen_scene("duplicates", 11050, 1, &g, err, sizeof err) == 0);
    uint32_t same = 0;
    for (uint32_t t = 0; t < g.ntris; t++)
        same += g.idx[3 * (size_t)t] == 0 && g.idx[3 * (size_t)t + 1] == 1 &&
                g.idx[3 * (size_t)t + 2] == 2;
    CHECKF(same == 10000, "%u copies of T1", same);
    gen_free(&g);
    /* slivers: huge boxes, tiny areas. */
    CHECK(gen_scene("slivers", 5000, 1, &g, err, sizeof err) == 0);
    for (uint32_t t = 0; t < g.ntris; t++) {
        const uint32_t *i = g.idx + 3 * (size_t)t;
        const double *a = g.v + 3 * (size_t)i[0], *b = g.v + 3 * (size_t)i[1],
                     *c = g.v + 3 * (size_t)i[2];
        double e1[3], e2[3], len2 = 0;
        for (int k = 0; k < 3; k++) {
            e1[k] = b[k] - a[k];
            e2[k] = c[k] - a[k];
            len2 += e1[k] * e1[k];
        }
        double cr[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
                        e1[0] * e2[1] - e1[1] * e2[0]};
        double width = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]) / sqrt(len2);
        CHECKF(sqrt(len2) >= 59 && sqrt(len2) <= 176, "sliver %u length %g", t, sqrt(len2));
        CHECKF(width < 0.11, "sliver %u width %g", t, width);
    }
    gen_free(&g);
    /* multiscale: sizes from 1e-6 to 1e3. */
    CHECK(gen_scene("multiscale", 12012, 1, &g, err, sizeof err) == 0);
    double smin = INFINITY, smax = 0;
    for (uint32_t t = 0; t < g.ntris; t++) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int v = 0; v < 3; v++)
            for (int k = 0; k < 3; k++) {
                double x = g.v[3 * (size_t)g.idx[3 * (size_t)t + v] + k];
                lo[k] = fmin(lo[k], x);
                hi[k] = fmax(hi[k], x);
            }
        double ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
        smin = fmin(smin, ext);
        smax = fmax(smax, ext);
    }
    CHECKF(smin < 1e-5 && smax > 1e3, "extents %g .. %g", smin, smax);
    gen_free(&g);
}

/* The OBJ text reads back to the same doubles and loads as the same mesh. */
static void test_write_obj(void)
{
    char err[256];
    for (int which = 0; which < 3; which++) {
        const char *kind = which == 0 ? "sphere" : which == 1 ? "far_offset" : "multiscale";
        gen_mesh g;
        CHECK(gen_scene(kind, 2000, 11, &g, err, sizeof err) == 0);
        FILE *f = tmpfile();
        CHECK(f);
        CHECKF(gen_write_obj(&g, f, err, sizeof err) == 0, "%s", err);
        long n = ftell(f);
        rewind(f);
        char *text = malloc((size_t)n + 1);
        CHECK(text && fread(text, 1, (size_t)n, f) == (size_t)n);
        text[n] = 0;
        fclose(f);
        /* Parse our own simple lines. */
        uint32_t nv = 0, nt = 0;
        int bad = 0;
        for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n")) {
            if (line[0] == 'v' && line[1] == ' ') {
                char *p = line + 2;
                for (int k = 0; k < 3; k++) {
                    double x = strtod(p, &p);
                    if (nv >= g.nverts || memcmp(&x, &g.v[3 * (size_t)nv + k], sizeof x) != 0)
                        bad++;
                }
                nv++;
            } else if (line[0] == 'f' && line[1] == ' ') {
                char *p = line + 2;
                for (int k = 0; k < 3; k++) {
                    unsigned long x = strtoul(p, &p, 10);
                    if (nt >= g.ntris || x != g.idx[3 * (size_t)nt + k] + 1ul)
                        bad++;
                }
                nt++;
            } else if (line[0] != '#') {
                bad++;
            }
        }
        CHECKF(!bad && nv == g.nverts && nt == g.ntris, "%s: %d mismatches", kind, bad);
        free(text);
        gen_free(&g);
    }
}

static void test_obj_loads(void)
{
    char err[256];
    gen_mesh g;
    CHECK(gen_scene("degenerate_mix", 3200, 2, &g, err, sizeof err) == 0);
    FILE *f = tmpfile();
    CHECK(f);
    CHECK(gen_write_obj(&g, f, err, sizeof err) == 0);
    long n = ftell(f);
    rewind(f);
    char *text = malloc((size_t)n);
    CHECK(text && fread(text, 1, (size_t)n, f) == (size_t)n);
    fclose(f);
    mesh_t a, b;
    int rc = mesh_load_memory(text, (size_t)n, MESH_FMT_OBJ, NULL, &a, err, sizeof err);
    free(text);
    CHECKF(rc == 0, "%s", err);
    CHECK(gen_to_mesh(&g, &b, err, sizeof err) == 0);
    CHECK(a.ntris == b.ntris && a.nverts == b.nverts && a.degenerate == b.degenerate);
    CHECK(memcmp(a.pos, b.pos, 3 * sizeof(float) * a.nverts) == 0);
    CHECK(memcmp(a.idx, b.idx, 3 * sizeof(uint32_t) * a.ntris) == 0);
    mesh_free(&a);
    mesh_free(&b);
    gen_free(&g);
}

static void test_errors(void)
{
    char err[256];
    gen_mesh g;
    memset(&g, 0x55, sizeof g);
    CHECK(gen_scene("teapot", 100, 1, &g, err, sizeof err) == BVH_EINVAL);
    CHECKF(strstr(err, "teapot") && strstr(err, "sphere"), "'%s'", err);
    CHECK(g.v == NULL && g.idx == NULL && g.ntris == 0);
    CHECK(gen_scene("sphere", 0, 1, &g, err, sizeof err) == BVH_EINVAL);
    CHECK(gen_scene("soup", UINT32_MAX, 1, &g, err, sizeof err) == BVH_EINVAL);
    CHECK(gen_scene(NULL, 10, 1, &g, err, sizeof err) == BVH_EINVAL);
    CHECK(g.v == NULL && g.idx == NULL);
    gen_free(&g); /* harmless on an empty scene */
    /* gen_kinds names exactly the kinds that work. */
    char list[256];
    snprintf(list, sizeof list, "%s", gen_kinds());
    int count = 0;
    for (char *k = strtok(list, " "); k; k = strtok(NULL, " ")) {
        CHECKF(gen_scene(k, 50, 1, &g, err, sizeof err) == 0, "%s: %s", k, err);
        gen_free(&g);
        count++;
    }
    CHECK(count == (int)NKINDS);
}

/* The test soups (gen_soup_box): counts, the box, flat, determinism, errors. */
static void test_soup_box(void)
{
    char err[256];
    gen_mesh a, b;
    CHECK(gen_soup_box(500, 9, -1, 2, 0.3, 0, &a, err, sizeof err) == 0);
    CHECK(a.ntris == 500 && a.nverts == 1500);
    for (uint32_t i = 0; i < 3 * a.nverts; i++)
        CHECKF(a.v[i] >= -1.15 && a.v[i] < 1.15, "coordinate %g", a.v[i]);
    CHECK(gen_soup_box(500, 9, -1, 2, 0.3, 0, &b, err, sizeof err) == 0);
    CHECK(!memcmp(a.v, b.v, 9 * 500 * sizeof *a.v) && !memcmp(a.idx, b.idx, 1500 * sizeof *a.idx));
    gen_free(&b);
    CHECK(gen_soup_box(500, 10, -1, 2, 0.3, 0, &b, err, sizeof err) == 0);
    CHECK(memcmp(a.v, b.v, 9 * 500 * sizeof *a.v) != 0);
    gen_free(&a);
    gen_free(&b);
    CHECK(gen_soup_box(300, 3, 0, 1, 0.05, 1, &a, err, sizeof err) == 0);
    int flat = 1;
    for (uint32_t i = 0; i < a.nverts; i++)
        flat &= a.v[3 * i + 2] == 0;
    CHECK(flat);
    gen_free(&a);
    CHECK(gen_soup_box(0, 3, 0, 1, 0.05, 0, &a, err, sizeof err) == BVH_EINVAL);
    CHECK(a.v == NULL && a.idx == NULL);
}

static const test_case cases[] = {
    {"counts", test_counts},
    {"deterministic", test_deterministic},
    {"closed", test_closed},
    {"degenerate_mix", test_degenerate_mix},
    {"far_offset", test_far_offset},
    {"hard_shapes", test_hard_shapes},
    {"write_obj", test_write_obj},
    {"obj_loads", test_obj_loads},
    {"errors", test_errors},
    {"soup_box", test_soup_box},
    {NULL, NULL},
};

TEST_MAIN(cases)
