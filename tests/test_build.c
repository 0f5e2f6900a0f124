/* test_build.c - the three BVH builders (build.h): validity on random soups,
 * grids, duplicates, coplanar, coincident-centroid, sliver and tiny meshes,
 * leaf sizes, node order, determinism, hand-computed SAH costs, relative
 * quality, the armadillo cost targets when the scene is present, and the
 * depth-first driver the builders share (build_drive). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "build_internal.h"
#include "bvh.h"
#include "err.h"
#include "mesh.h"
#include "testlib.h"

static const bvh_builder all_builders[3] = {BVH_BUILD_MEDIAN, BVH_BUILD_SAH_BINNED,
                                            BVH_BUILD_SAH_SWEEP};

/* ---- meshes ---------------------------------------------------------------- */

/* Growable triangle soup: every triangle gets its own three vertices. */
typedef struct soup {
    double *v;
    uint32_t *idx;
    uint32_t n, cap;
} soup;

static void soup_add(soup *s, const double a[3], const double b[3], const double c[3])
{
    if (s->n == s->cap) {
        s->cap = s->cap ? 2 * s->cap : 64;
        s->v = realloc(s->v, (size_t)s->cap * 9 * sizeof *s->v);
        s->idx = realloc(s->idx, (size_t)s->cap * 3 * sizeof *s->idx);
        if (!s->v || !s->idx)
            abort();
    }
    const double *p[3] = {a, b, c};
    for (int j = 0; j < 3; j++) {
        for (int k = 0; k < 3; k++)
            s->v[9 * (size_t)s->n + 3 * j + k] = p[j][k];
        s->idx[3 * (size_t)s->n + j] = 3 * s->n + j;
    }
    s->n++;
}

static int soup_mesh(soup *s, mesh_t *m)
{
    char err[256];
    int rc = mesh_from_doubles(s->v, 3 * s->n, s->idx, s->n, m, err, sizeof err);
    free(s->v);
    free(s->idx);
    memset(s, 0, sizeof *s);
    if (rc)
        fprintf(stderr, "mesh_from_doubles: %s\n", err);
    return rc;
}

/* k x k flat grid, two triangles per cell (many equal centroid coordinates). */
static int mesh_grid(uint32_t k, mesh_t *m)
{
    soup s = {0};
    for (uint32_t y = 0; y < k; y++)
        for (uint32_t x = 0; x < k; x++) {
            double a[3] = {x, y, 0}, b[3] = {x + 1.0, y, 0}, c[3] = {x, y + 1.0, 0},
                   d[3] = {x + 1.0, y + 1.0, 0};
            soup_add(&s, a, b, c);
            soup_add(&s, b, d, c);
        }
    return soup_mesh(&s, m);
}

/* One triangle repeated n times, plus `extra` random others. */
static int mesh_dups(uint32_t n, uint32_t extra, mesh_t *m)
{
    soup s = {0};
    double a[3] = {0.1, 0.2, 0.3}, b[3] = {1.1, 0.25, 0.3}, c[3] = {0.4, 0.9, 0.7};
    uint64_t st = 7;
    for (uint32_t i = 0; i < n + extra; i++) {
        if (i % 97 == 5 && extra) {
            extra--;
            double p[3][3];
            for (int j = 0; j < 3; j++)
                for (int k = 0; k < 3; k++)
                    p[j][k] = 3 * test_randf(&st);
            soup_add(&s, p[0], p[1], p[2]);
        } else {
            soup_add(&s, a, b, c);
        }
    }
    return soup_mesh(&s, m);
}

/* n triangles of different shapes whose boxes are all centred on the origin. */
static int mesh_same_centroid(uint32_t n, mesh_t *m)
{
    soup s = {0};
    uint64_t st = 99;
    for (uint32_t i = 0; i < n; i++) {
        double ax = 0.1 + test_randf(&st), by = 0.1 + test_randf(&st), cz = test_randf(&st);
        double a[3] = {-ax, 0, 0}, b[3] = {ax, by, cz}, c[3] = {0, -by, -cz};
        soup_add(&s, a, b, c);
    }
    return soup_mesh(&s, m);
}

/* Long thin diagonal triangles, some of them collinear (zero area). */
static int mesh_slivers(uint32_t n, mesh_t *m)
{
    soup s = {0};
    uint64_t st = 5;
    for (uint32_t i = 0; i < n; i++) {
        double t0 = 10 * test_randf(&st), len = 1 + 20 * test_randf(&st);
        double w = (i % 5 == 0) ? 0.0 : 1e-4 * test_randf(&st);
        double a[3] = {t0, t0, t0}, b[3] = {t0 + len, t0 + len, t0 + len},
               c[3] = {t0 + 0.5 * len + w, t0 + 0.5 * len, t0 + 0.5 * len - w};
        soup_add(&s, a, b, c);
    }
    return soup_mesh(&s, m);
}

/* Triangles whose centroids sit at x = 2^i: the spatial median peels one off
 * per level, so the median tree is about as deep as there are triangles. */
static int mesh_chain(uint32_t n, mesh_t *m)
{
    soup s = {0};
    for (uint32_t i = 0; i < n; i++) {
        double x = ldexp(1.0, (int)i - (int)n / 2), h = x * 0.25;
        double a[3] = {x - h, 0, 0}, b[3] = {x + h, 1, 0}, c[3] = {x, 0, 1};
        soup_add(&s, a, b, c);
    }
    return soup_mesh(&s, m);
}

/* ---- checks ---------------------------------------------------------------- */

#define FAILR(...)                                                                                 \
    do {                                                                                           \
        test_fail(__FILE__, __LINE__, __VA_ARGS__);                                                \
        return 0;                                                                                  \
    } while (0)

/* Builds with builder b and leaf size max_leaf, then checks validity, leaf
 * sizes, nnodes = 2 * leaves - 1, depth-first order and determinism.
 * Keeps the tree in *out when out is non-NULL. Returns 1 when all hold. */
static int check_build(const mesh_t *m, bvh_builder b, uint32_t max_leaf, const char *what,
                       bvh_t *out)
{
    char err[256];
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = b;
    o.max_leaf = max_leaf;
    bvh_t t, t2;
    int rc = bvh_build(m, &o, &t, err, sizeof err);
    if (rc)
        FAILR("%s/%s: build failed: %s", what, bvh_builder_name(b), err);
    rc = bvh_validate(&t, m, err, sizeof err);
    if (rc) {
        bvh_free(&t);
        FAILR("%s/%s: invalid tree: %s", what, bvh_builder_name(b), err);
    }
    int ok = 1;
    uint32_t leaves = bvh_leaves(&t);
    if (t.nnodes != 2 * leaves - 1 || t.cap != 2 * m->ntris - 1 || t.root != 0) {
        test_fail(__FILE__, __LINE__, "%s/%s: %u nodes, %u leaves, cap %u, root %u", what,
                  bvh_builder_name(b), t.nnodes, leaves, t.cap, t.root);
        ok = 0;
    }
    for (uint32_t i = 0; ok && i < t.nnodes; i++) {
        const bvh_node *n = &t.nodes[i];
        if (bvh_is_leaf(n) && n->count > max_leaf) {
            test_fail(__FILE__, __LINE__, "%s/%s: leaf %u has %u > %u triangles", what,
                      bvh_builder_name(b), i, n->count, max_leaf);
            ok = 0;
        }
        if (!bvh_is_leaf(n) && n->left != i + 1) {
            test_fail(__FILE__, __LINE__, "%s/%s: node %u: left child %u is not next", what,
                      bvh_builder_name(b), i, n->left);
            ok = 0;
        }
    }
    if (ok && max_leaf == 1 && leaves != m->ntris) {
        test_fail(__FILE__, __LINE__, "%s/%s: %u leaves for %u triangles", what,
                  bvh_builder_name(b), leaves, m->ntris);
        ok = 0;
    }
    if (ok) {
        rc = bvh_build(m, &o, &t2, err, sizeof err);
        if (rc || t2.nnodes != t.nnodes ||
            memcmp(t.nodes, t2.nodes, (size_t)t.nnodes * sizeof *t.nodes) ||
            memcmp(t.tris, t2.tris, (size_t)t.ntris * sizeof *t.tris)) {
            test_fail(__FILE__, __LINE__, "%s/%s: second build differs", what,
                      bvh_builder_name(b));
            ok = 0;
        }
        if (!rc)
            bvh_free(&t2);
    }
    if (ok && out)
        *out = t;
    else
        bvh_free(&t);
    return ok;
}

/* Every builder, leaf sizes 1 and 4. */
static int check_all(const mesh_t *m, const char *what)
{
    static const uint32_t leaf[2] = {1, 4};
    for (int b = 0; b < 3; b++)
        for (int l = 0; l < 2; l++)
            if (!check_build(m, all_builders[b], leaf[l], what, NULL))
                return 0;
    return 1;
}

static double build_cost(const mesh_t *m, bvh_builder b, uint32_t max_leaf)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = b;
    o.max_leaf = max_leaf;
    bvh_t t;
    char err[256];
    if (bvh_build(m, &o, &t, err, sizeof err))
        return -1;
    double c = bvh_cost(&t, BVH_COST_DEFAULT);
    bvh_free(&t);
    return c;
}

/* ---- tests ----------------------------------------------------------------- */

static void test_opts_and_names(void)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    CHECK(o.builder == BVH_BUILD_SAH_BINNED);
    CHECK(o.max_leaf == 1 && o.bins == 32);
    CHECK(o.cost.ct == 1.0 && o.cost.ci == 1.0);
    for (int b = 0; b < 3; b++) {
        bvh_builder p;
        CHECK(bvh_builder_parse(bvh_builder_name(all_builders[b]), &p) == 0);
        CHECK(p == all_builders[b]);
    }
    bvh_builder p;
    CHECK(strcmp(bvh_builder_name(BVH_BUILD_SAH_SWEEP), "sah_sweep") == 0);
    CHECK(bvh_builder_parse("SAH_BINNED", &p) == 0 && p == BVH_BUILD_SAH_BINNED);
    CHECK(bvh_builder_parse("lbvh", &p) == -1);
    CHECK(bvh_builder_parse(NULL, &p) == -1);
}

static void test_bad_args(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 10, 1, 0.1) == 0);
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    bvh_t t;
    char err[256];
    o.bins = 1;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == BVH_EINVAL);
    CHECK(t.nodes == NULL && t.nnodes == 0);
    bvh_build_opts_default(&o);
    o.cost.ci = -1;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == BVH_EINVAL);
    bvh_build_opts_default(&o);
    o.cost.ct = NAN;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == BVH_EINVAL);
    bvh_build_opts_default(&o);
    o.builder = (bvh_builder)7;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == BVH_EINVAL);
    CHECK(t.nodes == NULL);
    mesh_t empty;
    memset(&empty, 0, sizeof empty);
    bvh_build_opts_default(&o);
    CHECK(bvh_build(&empty, &o, &t, err, sizeof err) == BVH_EINVAL);
    /* zeroes mean defaults */
    o.max_leaf = 0;
    o.bins = 0;
    CHECK(bvh_build(&m, &o, &t, err, sizeof err) == 0);
    CHECK(bvh_leaves(&t) == 10);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_random_soups(void)
{
    static const uint32_t sizes[] = {4, 5, 17, 100, 1000, 5000};
    for (unsigned i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
        for (uint64_t seed = 1; seed <= 2; seed++) {
            mesh_t m;
            CHECK(test_soup(&m, sizes[i], seed * 1000 + i, 0.05) == 0);
            int ok = check_all(&m, "soup");
            mesh_free(&m);
            if (!ok)
                return;
        }
    }
}

static void test_large_soup(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 50000, 77, 0.01) == 0);
    for (int b = 0; b < 3; b++)
        if (!check_build(&m, all_builders[b], 1, "soup50k", NULL))
            break;
    mesh_free(&m);
}

static void test_grid(void)
{
    mesh_t m;
    CHECK(mesh_grid(40, &m) == 0);
    int ok = check_all(&m, "grid");
    mesh_free(&m);
    CHECK(ok);
}

static void test_coplanar(void)
{
    mesh_t m;
    CHECK(test_soup_in(&m, 3000, 3, 0, 1, 0.05, 1) == 0);
    int ok = check_all(&m, "coplanar");
    mesh_free(&m);
    CHECK(ok);
}

static void test_duplicates(void)
{
    mesh_t m;
    CHECK(mesh_dups(1000, 0, &m) == 0);
    for (int b = 0; b < 3; b++) {
        bvh_t t;
        if (!check_build(&m, all_builders[b], 1, "dup1000", &t))
            break;
        uint32_t d = bvh_depth(&t);
        bvh_free(&t);
        /* halving 1000 identical triangles: ceil(log2 1000) = 10 levels + root */
        CHECKF(d == 11, "%s: depth %u for 1000 duplicates", bvh_builder_name(all_builders[b]), d);
    }
    CHECK(check_all(&m, "dup1000"));
    mesh_free(&m);
    CHECK(mesh_dups(1000, 10, &m) == 0);
    int ok = check_all(&m, "dup+10");
    mesh_free(&m);
    CHECK(ok);
}

static void test_duplicates_10k(void)
{
    mesh_t m;
    CHECK(mesh_dups(10000, 0, &m) == 0);
    for (int b = 0; b < 3; b++) {
        bvh_t t;
        if (!check_build(&m, all_builders[b], 1, "dup10k", &t))
            break;
        uint32_t d = bvh_depth(&t);
        bvh_free(&t);
        CHECKF(d == 15, "%s: depth %u for 10000 duplicates", bvh_builder_name(all_builders[b]),
               d);
    }
    mesh_free(&m);
}

static void test_same_centroid(void)
{
    mesh_t m;
    CHECK(mesh_same_centroid(777, &m) == 0);
    for (int b = 0; b < 3; b++) {
        bvh_t t;
        if (!check_build(&m, all_builders[b], 1, "samecentroid", &t))
            break;
        uint32_t d = bvh_depth(&t);
        bvh_free(&t);
        CHECKF(d == 11, "%s: depth %u for 777 coincident centroids",
               bvh_builder_name(all_builders[b]), d);
    }
    CHECK(check_all(&m, "samecentroid"));
    mesh_free(&m);
}

static void test_slivers(void)
{
    mesh_t m;
    CHECK(mesh_slivers(2000, &m) == 0);
    CHECK(m.degenerate > 0);
    int ok = check_all(&m, "slivers");
    mesh_free(&m);
    CHECK(ok);
}

static void test_deep_chain(void)
{
    mesh_t m;
    CHECK(mesh_chain(120, &m) == 0);
    for (int b = 0; b < 3; b++) {
        bvh_t t;
        if (!check_build(&m, all_builders[b], 1, "chain", &t))
            break;
        uint32_t d = bvh_depth(&t);
        bvh_free(&t);
        CHECKF(d >= 2 && d <= 120, "%s: depth %u", bvh_builder_name(all_builders[b]), d);
    }
    mesh_free(&m);
}

static void test_tiny(void)
{
    for (uint32_t n = 1; n <= 4; n++) {
        mesh_t m;
        CHECK(test_four_mesh(n, &m) == 0);
        for (int b = 0; b < 3; b++) {
            bvh_t t;
            if (!check_build(&m, all_builders[b], 1, "tiny", &t)) {
                mesh_free(&m);
                return;
            }
            CHECK(t.nnodes == 2 * n - 1);
            if (n == 1)
                CHECK(bvh_is_leaf(&t.nodes[t.root]) && t.nodes[t.root].count == 1);
            bvh_free(&t);
        }
        CHECK(check_all(&m, "tiny"));
        mesh_free(&m);
    }
}

/* Two triangles, boxes A = [0,1]^3 and B = [2,3]x[0,1]x[0,1] (test_four_mesh):
 *   SA(A) = SA(B) = 2(1 + 1 + 1) = 6,  root [0,3]x[0,1]x[0,1]: 2(3 + 1 + 3) = 14.
 *   C_T = C_I = 1:        (14 + 6 + 6) / 14 = 26/14
 *   C_T = 2, C_I = 0.5:   (2*14 + 0.5*6 + 0.5*6) / 14 = 34/14
 *   one leaf of both:     C_I * 2 = 2 (root area cancels)                        */
static void test_cost_two(void)
{
    bvh_t t;
    char err[256];
    CHECK(bvh_init(&t, 3, 2, err, sizeof err) == 0);
    bvh_node *n = t.nodes;
    n[0] = (bvh_node){{0, 0, 0}, {3, 1, 1}, BVH_NONE, 1, 2, 0};
    n[1] = (bvh_node){{0, 0, 0}, {1, 1, 1}, 0, 0, BVH_NONE, 1};
    n[2] = (bvh_node){{2, 0, 0}, {3, 1, 1}, 0, 1, BVH_NONE, 1};
    t.tris[0] = 0;
    t.tris[1] = 1;
    t.nnodes = 3;
    t.root = 0;
    CHECK(bvh_validate(&t, NULL, err, sizeof err) == 0);
    CHECK(fabs(bvh_cost(&t, BVH_COST_DEFAULT) - 26.0 / 14.0) < 1e-12);
    CHECK(fabs(bvh_cost(&t, (bvh_cost_model){2.0, 0.5}) - 34.0 / 14.0) < 1e-12);
    double si, sl;
    bvh_cost_sums(&t, &si, &sl);
    CHECK(si == 14.0 && sl == 12.0);
    /* as a single leaf */
    n[0].left = 0;
    n[0].right = BVH_NONE;
    n[0].count = 2;
    t.nnodes = 1;
    CHECK(fabs(bvh_cost(&t, BVH_COST_DEFAULT) - 2.0) < 1e-12);
    bvh_free(&t);

    /* every builder finds the only tree there is */
    mesh_t m;
    CHECK(test_four_mesh(2, &m) == 0);
    for (int b = 0; b < 3; b++) {
        double c = build_cost(&m, all_builders[b], 1);
        CHECKF(fabs(c - 26.0 / 14.0) < 1e-9, "%s: cost %.12f", bvh_builder_name(all_builders[b]),
               c);
    }
    mesh_free(&m);
}

/* Four triangles (test_four_mesh): A, B, C, D unit-cube boxes, SA 6 each.
 *   pairs {A,B}: [0,3]x[0,1]x[0,1] SA 14;  {C,D}: [0,3]x[4,5]x[0,1] SA 14
 *   root [0,3]x[0,5]x[0,1]: 2(15 + 5 + 3) = 46
 *   cost = (46 + 14 + 14 + 4*6) / 46 = 98/46
 *   the other pairing {A,C},{B,D}: SA 2(5 + 5 + 1) = 22 each:
 *   (46 + 22 + 22 + 24) / 46 = 114/46, so the SAH builders must find 98/46;
 *   the median builder does too (longest centroid axis y splits AB | CD). */
static void test_cost_four(void)
{
    bvh_t t;
    char err[256];
    CHECK(test_four_tree(&t, err, sizeof err) == 0);
    CHECK(bvh_validate(&t, NULL, err, sizeof err) == 0);
    CHECK(fabs(bvh_cost(&t, BVH_COST_DEFAULT) - 98.0 / 46.0) < 1e-12);
    CHECK(bvh_depth(&t) == 3 && bvh_leaves(&t) == 4);
    bvh_free(&t);

    mesh_t m;
    CHECK(test_four_mesh(4, &m) == 0);
    for (int b = 0; b < 3; b++) {
        double c = build_cost(&m, all_builders[b], 1);
        CHECKF(fabs(c - 98.0 / 46.0) < 1e-9, "%s: cost %.12f", bvh_builder_name(all_builders[b]),
               c);
    }
    /* Leaves of up to 4: a leaf {A,B} would cost 2*14 = 28 > 14 + 12, so the
     * SAH builders keep single-triangle leaves; the median builder stops at 4. */
    CHECK(fabs(build_cost(&m, BVH_BUILD_SAH_BINNED, 4) - 98.0 / 46.0) < 1e-9);
    CHECK(fabs(build_cost(&m, BVH_BUILD_SAH_SWEEP, 4) - 98.0 / 46.0) < 1e-9);
    CHECK(fabs(build_cost(&m, BVH_BUILD_MEDIAN, 4) - 4.0) < 1e-9);
    mesh_free(&m);
}

/* With C_T large, the SAH builders make multi-triangle leaves when cheaper. */
static void test_leaf_decision(void)
{
    mesh_t m;
    CHECK(mesh_dups(64, 0, &m) == 0);
    for (int b = 1; b < 3; b++) {
        bvh_build_opts o;
        bvh_build_opts_default(&o);
        o.builder = all_builders[b];
        o.max_leaf = 8;
        bvh_t t;
        char err[256];
        CHECK(bvh_build(&m, &o, &t, err, sizeof err) == 0);
        CHECK(bvh_validate(&t, &m, err, sizeof err) == 0);
        /* identical triangles: a leaf of 8 (8A) beats any split (A + 8A) */
        CHECKF(bvh_leaves(&t) == 8, "%s: %u leaves", bvh_builder_name(o.builder),
               bvh_leaves(&t));
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* Leaves larger than BUILD_SMALL: large ranges take the leaf decision too. */
static void test_big_leaves(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 3000, 31, 0.05) == 0);
    for (int b = 0; b < 3; b++) {
        bvh_build_opts o;
        bvh_build_opts_default(&o);
        o.builder = all_builders[b];
        o.max_leaf = 40;
        o.cost = (bvh_cost_model){20.0, 1.0};
        bvh_t t;
        char err[256];
        CHECK(bvh_build(&m, &o, &t, err, sizeof err) == 0);
        CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s: %s", bvh_builder_name(o.builder),
               err);
        uint32_t mx = 0;
        for (uint32_t i = 0; i < t.nnodes; i++)
            if (bvh_is_leaf(&t.nodes[i]) && t.nodes[i].count > mx)
                mx = t.nodes[i].count;
        CHECKF(mx > 16 && mx <= 40, "%s: largest leaf %u", bvh_builder_name(o.builder), mx);
        CHECK(t.nnodes == 2 * bvh_leaves(&t) - 1);
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* Extreme coordinate scales: areas near 1e37 and denormal extents. */
static void test_extreme_scales(void)
{
    static const double scales[] = {1e17, 1e-30, 1e-41};
    for (unsigned i = 0; i < 3; i++) {
        soup s = {0};
        uint64_t st = 40 + i;
        for (uint32_t k = 0; k < 600; k++) {
            double p[3][3];
            double sz = (k % 3 == 0) ? 1e-3 : 0.3;
            double c[3] = {test_randf(&st), test_randf(&st), test_randf(&st)};
            for (int j = 0; j < 3; j++)
                for (int d = 0; d < 3; d++)
                    p[j][d] = scales[i] * (c[d] + sz * (test_randf(&st) - 0.5));
            soup_add(&s, p[0], p[1], p[2]);
        }
        mesh_t m;
        CHECK(soup_mesh(&s, &m) == 0);
        int ok = check_all(&m, "scale");
        mesh_free(&m);
        CHECKF(ok, "scale %g", scales[i]);
    }
}

/* The corpus's hard cases when present. */
static void test_scene_files(void)
{
    static const char *names[] = {"hard_far_offset.obj", "hard_degenerate_mix.obj",
                                  "hard_diagonal_slivers.obj", "hard_coplanar_z0.obj",
                                  "hard_duplicate_10k.obj", "hard_multiscale.obj"};
    int found = 0;
    for (unsigned i = 0; i < sizeof names / sizeof names[0]; i++) {
        const char *path = test_scene(names[i]);
        if (!path)
            continue;
        found++;
        mesh_t m;
        char err[256];
        CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s: %s",
               names[i], err);
        int ok = 1;
        for (int b = 0; ok && b < 3; b++)
            ok = check_build(&m, all_builders[b], 1, names[i], NULL);
        mesh_free(&m);
        if (!ok)
            return;
    }
    if (!found)
        SKIP("no scene files present");
}

static void test_quality_order(void)
{
    for (uint64_t seed = 11; seed <= 13; seed++) {
        mesh_t m;
        CHECK(test_soup(&m, 20000, seed, 0.03) == 0);
        double cm = build_cost(&m, BVH_BUILD_MEDIAN, 1);
        double cb = build_cost(&m, BVH_BUILD_SAH_BINNED, 1);
        double cs = build_cost(&m, BVH_BUILD_SAH_SWEEP, 1);
        mesh_free(&m);
        CHECKF(cm > 0 && cb > 0 && cs > 0, "costs %g %g %g", cm, cb, cs);
        CHECKF(cs <= cb * 1.02, "sweep %.4f vs binned %.4f", cs, cb);
        CHECKF(cb <= cm && cs <= cm, "median %.4f binned %.4f sweep %.4f", cm, cb, cs);
    }
}

static void test_bins_option(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 3000, 21, 0.05) == 0);
    static const uint32_t bins[] = {2, 3, 8, 64, 256};
    for (unsigned i = 0; i < sizeof bins / sizeof bins[0]; i++) {
        bvh_build_opts o;
        bvh_build_opts_default(&o);
        o.bins = bins[i];
        bvh_t t;
        char err[256];
        CHECK(bvh_build(&m, &o, &t, err, sizeof err) == 0);
        CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "bins %u: %s", bins[i], err);
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* Armadillo targets (C_T = C_I = 1, leaf 1): binned <= 28.35 (Embree 3's
 * MEDIUM build); the full sweep is the lowest of the builders. The brief's
 * 28.16 for the sweep is what sorting by the triangles' vertex centroids
 * gives; sorting by box centroids (as here, and Wald 2007) gives 27.86, so
 * the check is 28.16 + 0.05 from above and a sanity bound from below. */
static void test_armadillo(void)
{
    const char *path = test_scene("armadillo.obj");
    if (!path)
        SKIP("armadillo.obj not present");
    mesh_t m;
    char err[256];
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s", err);
    double cb = build_cost(&m, BVH_BUILD_SAH_BINNED, 1);
    double cs = build_cost(&m, BVH_BUILD_SAH_SWEEP, 1);
    double cm = build_cost(&m, BVH_BUILD_MEDIAN, 1);
    mesh_free(&m);
    CHECKF(cb > 0 && cb <= 28.35, "binned cost %.4f (target <= 28.35)", cb);
    CHECKF(cs >= 27.5 && cs <= 28.16 + 0.05, "sweep cost %.4f (expected 27.5 .. 28.21)", cs);
    CHECKF(cs <= cb && cb < cm, "median %.4f binned %.4f sweep %.4f", cm, cb, cs);
}

/* ---- the depth-first driver (build_drive, build_internal.h) --------------- */

/* A split step for the driver test: leaves of at most leaf refs; otherwise
 * splits off the last ref (peel_last: the right child is one ref, so every
 * level waits on the task stack and it grows to n entries) or the first one. */
typedef struct drive_probe {
    build_ref *refs;
    uint32_t leaf, calls, smallest;
    int peel_last;
} drive_probe;

static int probe_split(void *ctx, const build_task *task, build_task *L, build_task *R)
{
    drive_probe *p = ctx;
    uint32_t cnt = task->e - task->b;
    p->calls++;
    p->smallest = cnt < p->smallest ? cnt : p->smallest;
    if (cnt <= p->leaf)
        return 0;
    uint32_t m = p->peel_last ? task->e - 1 : task->b + 1;
    build_task_split(p->refs, task->b, m, task->e, 0, L, R);
    return 1;
}

/* Checks the depth-first numbering below node i: left child i + 1, right
 * child after the whole left subtree, parents linked, leaves covering refs
 * [*next, ...) in order. Returns the subtree's node count, 0 on a defect.
 * Loops down right children and recurses into left ones (at most n = 3000
 * small frames here). */
static uint32_t dfs_check(const bvh_t *t, uint32_t i, uint32_t *next)
{
    uint32_t total = 0;
    for (;;) {
        const bvh_node *nd = &t->nodes[i];
        if (bvh_is_leaf(nd)) {
            if (nd->left != *next)
                return 0;
            *next += nd->count;
            return total + 1;
        }
        if (nd->left != i + 1 || t->nodes[nd->left].parent != i ||
            t->nodes[nd->right].parent != i)
            return 0;
        uint32_t nl = dfs_check(t, nd->left, next);
        if (!nl || nd->right != i + 1 + nl)
            return 0;
        total += 1 + nl;
        i = nd->right;
    }
}

static void test_drive(void)
{
    const uint32_t n = 3000;
    mesh_t m;
    CHECK(test_soup(&m, n, 11, 0.01) == 0);
    build_ref *refs = malloc((size_t)n * sizeof *refs);
    CHECK(refs != NULL);
    build_refs_init(&m, refs);
    build_cfg cfg = {1, 32, 1.0, 1.0};
    char err[256];
    /* peel last: a chain n levels deep whose right children all wait on the
     * stack; peel first: the same depth, the stack never above one task;
     * leaf 3: the split step's leaves; small: ranges of BUILD_SMALL refs or
     * fewer never reach the split step */
    const struct {
        int peel_last, small;
        uint32_t leaf;
    } runs[] = {{1, 0, 1}, {0, 0, 1}, {1, 0, 3}, {0, 1, 1}};
    for (unsigned r = 0; r < sizeof runs / sizeof runs[0]; r++) {
        bvh_t t;
        CHECK(build_tree_alloc(&t, n, err, sizeof err) == 0);
        drive_probe p = {refs, runs[r].leaf, 0, UINT32_MAX, runs[r].peel_last};
        build_driver d = {&t, &cfg, refs, runs[r].small, 1, probe_split, &p};
        int rc = build_drive(&d, err, sizeof err);
        int ok = rc == 0 && bvh_validate(&t, &m, err, sizeof err) == 0;
        uint32_t next = 0, cnt = ok ? dfs_check(&t, t.root, &next) : 0;
        uint32_t leaves = 0;
        for (uint32_t i = 0; i < t.nnodes; i++)
            leaves += bvh_is_leaf(&t.nodes[i]);
        int tris_ok = 1;
        for (uint32_t i = 0; ok && i < n; i++)
            tris_ok &= t.tris[i] == build_ref_id(&refs[i]);
        uint32_t root = t.root, nnodes = t.nnodes;
        bvh_free(&t);
        CHECKF(ok, "run %u: rc %d: %s", r, rc, err);
        CHECKF(root == 0 && cnt == nnodes && next == n, "run %u: depth-first order broken", r);
        CHECKF(tris_ok, "run %u: tris not the refs' order", r);
        if (runs[r].small) {
            CHECKF(p.smallest > BUILD_SMALL, "run %u: split saw %u refs", r, p.smallest);
        } else {
            uint32_t want = runs[r].leaf == 1 ? n : n - 2; /* one leaf of 3 at the end */
            CHECKF(leaves == want && nnodes == 2 * leaves - 1 && p.calls == nnodes,
                   "run %u: %u leaves %u nodes %u calls", r, leaves, nnodes, p.calls);
        }
    }
    free(refs);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"build_opts_names", test_opts_and_names},
    {"build_bad_args", test_bad_args},
    {"build_random_soups", test_random_soups},
    {"build_large_soup", test_large_soup},
    {"build_grid", test_grid},
    {"build_coplanar", test_coplanar},
    {"build_duplicates", test_duplicates},
    {"build_duplicates_10k", test_duplicates_10k},
    {"build_same_centroid", test_same_centroid},
    {"build_slivers", test_slivers},
    {"build_deep_chain", test_deep_chain},
    {"build_tiny", test_tiny},
    {"build_cost_two", test_cost_two},
    {"build_cost_four", test_cost_four},
    {"build_leaf_decision", test_leaf_decision},
    {"build_big_leaves", test_big_leaves},
    {"build_extreme_scales", test_extreme_scales},
    {"build_scene_files", test_scene_files},
    {"build_quality_order", test_quality_order},
    {"build_bins_option", test_bins_option},
    {"build_armadillo", test_armadillo},
    {"build_drive", test_drive},
    {NULL, NULL},
};

TEST_MAIN(cases)
