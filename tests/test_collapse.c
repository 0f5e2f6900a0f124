/* test_collapse.c - bvh_collapse (bvh.h): hand-computed cases, validity,
 * cost never rising, leaf sizes, depth-first order, every triangle kept, on
 * built trees, scrambled trees (leaves' ranges out of order, nodes shuffled)
 * and very deep trees. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "bvh.h"
#include "err.h"
#include "mesh.h"
#include "testlib.h"

/* ---- meshes ---------------------------------------------------------------- */

/* n copies of one triangle, or a row of unit triangles along x when spread. */
static int mesh_row(uint32_t n, int spread, mesh_t *m)
{
    double *v = malloc((size_t)n * 9 * sizeof *v);
    uint32_t *idx = malloc((size_t)n * 3 * sizeof *idx);
    if (!v || !idx)
        abort();
    for (uint32_t i = 0; i < n; i++) {
        double x = spread ? 2.0 * i : 0.0;
        double t[9] = {x, 0, 0, x + 1, 0, 0, x, 1, 1};
        memcpy(v + 9 * (size_t)i, t, sizeof t);
        for (int j = 0; j < 3; j++)
            idx[3 * (size_t)i + j] = 3 * i + j;
    }
    char err[256];
    int rc = mesh_from_doubles(v, 3 * n, idx, n, m, err, sizeof err);
    free(v);
    free(idx);
    return rc;
}

static int build(const mesh_t *m, bvh_builder b, uint32_t leaf, bvh_t *t)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.builder = b;
    o.max_leaf = leaf;
    char err[256];
    return bvh_build(m, &o, t, err, sizeof err);
}

/* ---- checks ---------------------------------------------------------------- */

#define FAILR(...)                                                                                 \
    do {                                                                                           \
        test_fail(__FILE__, __LINE__, __VA_ARGS__);                                                \
        return 0;                                                                                  \
    } while (0)

/* Largest leaf of a tree. */
static uint32_t max_leaf_size(const bvh_t *t)
{
    uint32_t mx = 0;
    for (uint32_t i = 0; i < t->nnodes; i++)
        if (bvh_is_leaf(&t->nodes[i]) && t->nodes[i].count > mx)
            mx = t->nodes[i].count;
    return mx;
}

/* Collapses a copy of t and checks: valid, cost not higher, leaves within
 * max(max_leaf, largest input leaf), nnodes = 2 * leaves - 1, depth-first
 * order with contiguous leaf ranges in node order. The collapsed cost goes
 * to *cost_out when non-NULL. */
static int check_collapse(const bvh_t *t, const mesh_t *m, bvh_cost_model cm, uint32_t max_leaf,
                          double *cost_out)
{
    char err[256];
    bvh_t c;
    if (bvh_copy(&c, t, err, sizeof err))
        FAILR("copy: %s", err);
    double before = bvh_cost(t, cm);
    uint32_t in_leaf = max_leaf_size(t);
    int rc = bvh_collapse(&c, m, cm, max_leaf, err, sizeof err);
    if (rc) {
        bvh_free(&c);
        FAILR("collapse(max_leaf %u): %s", max_leaf, err);
    }
    int ok = 1;
    double after = bvh_cost(&c, cm);
    uint32_t leaves = bvh_leaves(&c), lim = max_leaf > in_leaf ? max_leaf : in_leaf;
    if (bvh_validate(&c, m, err, sizeof err)) {
        test_fail(__FILE__, __LINE__, "max_leaf %u: invalid: %s", max_leaf, err);
        ok = 0;
    } else if (!(after <= before * (1 + 1e-12))) {
        test_fail(__FILE__, __LINE__, "max_leaf %u C_T %g C_I %g: cost %.12f > %.12f", max_leaf,
                  cm.ct, cm.ci, after, before);
        ok = 0;
    } else if (c.nnodes != 2 * leaves - 1 || c.root != 0 || c.ntris != t->ntris) {
        test_fail(__FILE__, __LINE__, "%u nodes for %u leaves, root %u", c.nnodes, leaves, c.root);
        ok = 0;
    } else if (max_leaf_size(&c) > lim) {
        test_fail(__FILE__, __LINE__, "leaf of %u > %u", max_leaf_size(&c), lim);
        ok = 0;
    }
    /* depth-first: left child next; leaves' ranges follow node order */
    uint32_t next = 0;
    for (uint32_t i = 0; ok && i < c.nnodes; i++) {
        const bvh_node *n = &c.nodes[i];
        if (!bvh_is_leaf(n) && n->left != i + 1) {
            test_fail(__FILE__, __LINE__, "node %u: left child %u not next", i, n->left);
            ok = 0;
        } else if (bvh_is_leaf(n)) {
            if (n->left != next) {
                test_fail(__FILE__, __LINE__, "leaf %u starts at %u, expected %u", i, n->left,
                          next);
                ok = 0;
            }
            next += n->count;
        }
    }
    if (ok && cost_out)
        *cost_out = after;
    bvh_free(&c);
    return ok;
}

/* A copy of t with nodes stored in a random order and the leaves' triangle
 * ranges laid out in a random order (as the optimizer leaves them). */
static int scramble(const bvh_t *t, uint64_t seed, bvh_t *out)
{
    char err[256];
    if (bvh_init(out, t->cap, t->ntris, err, sizeof err))
        return -1;
    uint32_t n = t->nnodes;
    uint32_t *perm = malloc((size_t)n * sizeof *perm);
    if (!perm)
        abort();
    uint64_t st = seed;
    for (uint32_t i = 0; i < n; i++)
        perm[i] = i;
    for (uint32_t i = n; i > 1; i--) {
        uint32_t j = (uint32_t)(test_rand(&st) % i);
        uint32_t x = perm[i - 1];
        perm[i - 1] = perm[j];
        perm[j] = x;
    }
    /* perm[old] = new */
    for (uint32_t i = 0; i < n; i++) {
        bvh_node nd = t->nodes[i];
        if (nd.parent != BVH_NONE)
            nd.parent = perm[nd.parent];
        if (!bvh_is_leaf(&nd)) {
            nd.left = perm[nd.left];
            nd.right = perm[nd.right];
        }
        out->nodes[perm[i]] = nd;
    }
    /* lay the leaves' ranges out in new-index order (differs from DFS order) */
    uint32_t pos = 0;
    for (uint32_t k = 0; k < n; k++) {
        bvh_node *nd = &out->nodes[k];
        if (!bvh_is_leaf(nd))
            continue;
        /* still the old range: copy its triangles to the new place */
        memcpy(out->tris + pos, t->tris + nd->left, (size_t)nd->count * sizeof *out->tris);
        nd->left = pos;
        pos += nd->count;
    }
    out->nnodes = n;
    out->root = perm[t->root];
    free(perm);
    return pos == t->ntris ? 0 : -1;
}

/* ---- tests ----------------------------------------------------------------- */

/* The four-triangle tree of test_build.c (unit-cube boxes A, B, C, D):
 *   SA: leaves 6 each, {A,B} = {C,D} = 14, root 46; tris 0..3 = A..D.
 * C_T = 1, C_I = 1, max_leaf 2: leaf {A,B} costs 2*14 = 28 > 14 + 6 + 6 = 26:
 *   nothing changes, cost (46 + 28 + 24) / 46 = 98/46.
 * C_T = 3, max_leaf 2: 28 < 3*14 + 12 = 54: both pairs collapse;
 *   cost (3*46 + 28 + 28) / 46 = 194/46 (before: (3*(46+14+14) + 24)/46 = 246/46).
 * C_T = 3, max_leaf 4: root as a leaf 4*46 = 184 <= 3*46 + 28 + 28 = 194:
 *   a single leaf, cost 184/46 = 4. */
static void test_hand_four(void)
{
    bvh_t t;
    char err[256];
    CHECK(test_four_tree(&t, err, sizeof err) == 0);
    CHECK(bvh_validate(&t, NULL, err, sizeof err) == 0);
    bvh_cost_model c1 = {1, 1}, c3 = {3, 1};
    CHECK(fabs(bvh_cost(&t, c3) - 246.0 / 46.0) < 1e-12);

    bvh_t a;
    CHECK(bvh_copy(&a, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&a, NULL, c1, 2, err, sizeof err) == 0);
    CHECK(a.nnodes == 7 && bvh_leaves(&a) == 4);
    CHECK(fabs(bvh_cost(&a, c1) - 98.0 / 46.0) < 1e-12);
    bvh_free(&a);

    CHECK(bvh_copy(&a, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&a, NULL, c3, 2, err, sizeof err) == 0);
    CHECK(bvh_validate(&a, NULL, err, sizeof err) == 0);
    CHECK(a.nnodes == 3 && bvh_leaves(&a) == 2);
    CHECK(a.nodes[1].count == 2 && a.nodes[2].count == 2);
    CHECK(fabs(bvh_cost(&a, c3) - 194.0 / 46.0) < 1e-12);
    /* the leaves keep their pairs: {A,B} then {C,D} */
    CHECK(a.nodes[1].left == 0 && a.nodes[2].left == 2);
    CHECK((a.tris[0] | a.tris[1]) == 1 && (a.tris[2] | a.tris[3]) == 3);
    bvh_free(&a);

    CHECK(bvh_copy(&a, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&a, NULL, c3, 4, err, sizeof err) == 0);
    CHECK(bvh_validate(&a, NULL, err, sizeof err) == 0);
    CHECK(a.nnodes == 1 && a.nodes[0].count == 4 && a.nodes[0].parent == BVH_NONE);
    CHECK(fabs(bvh_cost(&a, c3) - 4.0) < 1e-12);
    bvh_free(&a);
    bvh_free(&t);
}

/* Two identical triangles (SA A): keeping costs C_T*A + 2*C_I*A = 3A, a leaf
 * 2A, so max_leaf 2 collapses them; max_leaf 1 cannot. */
static void test_hand_two(void)
{
    mesh_t m;
    CHECK(mesh_row(2, 0, &m) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_SWEEP, 1, &t) == 0);
    CHECK(t.nnodes == 3);
    char err[256];
    bvh_t a;
    CHECK(bvh_copy(&a, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&a, &m, BVH_COST_DEFAULT, 1, err, sizeof err) == 0);
    CHECK(a.nnodes == 3);
    CHECK(fabs(bvh_cost(&a, BVH_COST_DEFAULT) - 3.0) < 1e-12);
    bvh_free(&a);
    CHECK(bvh_copy(&a, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&a, &m, BVH_COST_DEFAULT, 2, err, sizeof err) == 0);
    CHECK(a.nnodes == 1 && a.nodes[0].count == 2);
    CHECK(bvh_validate(&a, &m, err, sizeof err) == 0);
    CHECK(fabs(bvh_cost(&a, BVH_COST_DEFAULT) - 2.0) < 1e-12);
    bvh_free(&a);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_bad_args(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 50, 1, 0.1) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
    char err[256];
    CHECK(bvh_collapse(&t, &m, BVH_COST_DEFAULT, 0, err, sizeof err) == BVH_EINVAL);
    CHECK(bvh_validate(&t, &m, err, sizeof err) == 0 && t.nnodes == 99);
    bvh_free(&t);
    CHECK(bvh_collapse(&t, &m, BVH_COST_DEFAULT, 4, err, sizeof err) == BVH_EINVAL);
    mesh_free(&m);
}

static void test_built_trees(void)
{
    static const bvh_cost_model models[] = {{1, 1}, {3, 1}, {1, 4}, {0.25, 1}};
    static const uint32_t leafs[] = {1, 2, 4, 8, 16};
    static const bvh_builder builders[] = {BVH_BUILD_MEDIAN, BVH_BUILD_SAH_BINNED,
                                           BVH_BUILD_SAH_SWEEP};
    for (uint64_t seed = 1; seed <= 3; seed++) {
        mesh_t m;
        CHECK(test_soup(&m, seed == 1 ? 3 : 2000 * (uint32_t)seed, seed, 0.04) == 0);
        for (int b = 0; b < 3; b++) {
            bvh_t t;
            CHECK(build(&m, builders[b], 1, &t) == 0);
            for (unsigned c = 0; c < sizeof models / sizeof models[0]; c++)
                for (unsigned l = 0; l < sizeof leafs / sizeof leafs[0]; l++)
                    if (!check_collapse(&t, &m, models[c], leafs[l], NULL)) {
                        bvh_free(&t);
                        mesh_free(&m);
                        return;
                    }
            bvh_free(&t);
        }
        mesh_free(&m);
    }
}

/* Collapsing actually merges leaves when C_T is high, and a second collapse
 * changes nothing. */
static void test_merges_and_idempotent(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 5000, 9, 0.05) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
    char err[256];
    bvh_cost_model cm = {2, 1};
    double before = bvh_cost(&t, cm);
    CHECK(bvh_collapse(&t, &m, cm, 8, err, sizeof err) == 0);
    double once = bvh_cost(&t, cm);
    uint32_t nodes = t.nnodes;
    CHECKF(once < before * 0.99, "cost %.4f -> %.4f", before, once);
    CHECK(bvh_leaves(&t) < 5000 && max_leaf_size(&t) > 1 && max_leaf_size(&t) <= 8);
    CHECK(bvh_collapse(&t, &m, cm, 8, err, sizeof err) == 0);
    CHECK(t.nnodes == nodes);
    CHECK(fabs(bvh_cost(&t, cm) - once) <= 1e-12 * once);
    CHECK(bvh_validate(&t, &m, err, sizeof err) == 0);
    bvh_free(&t);
    mesh_free(&m);
}

/* Leaves already larger than max_leaf stay as they are. */
static void test_big_leaves_kept(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 3000, 4, 0.05) == 0);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_MEDIAN, 8, &t) == 0);
    CHECK(max_leaf_size(&t) > 2);
    CHECK(check_collapse(&t, &m, BVH_COST_DEFAULT, 2, NULL));
    CHECK(check_collapse(&t, &m, (bvh_cost_model){4, 1}, 2, NULL));
    bvh_free(&t);
    mesh_free(&m);
}

/* Node storage and leaf ranges out of order give the same result as the
 * ordered tree. */
static void test_scrambled(void)
{
    mesh_t m;
    CHECK(test_soup(&m, 4000, 12, 0.05) == 0);
    bvh_t t, s;
    CHECK(build(&m, BVH_BUILD_SAH_SWEEP, 1, &t) == 0);
    CHECK(scramble(&t, 77, &s) == 0);
    char err[256];
    CHECKF(bvh_validate(&s, &m, err, sizeof err) == 0, "scrambled: %s", err);
    CHECK(s.root != t.root);
    static const uint32_t leafs[] = {1, 3, 8};
    for (unsigned l = 0; l < 3; l++) {
        double c1 = 0, c2 = 0;
        bvh_cost_model cm = {1.5, 1};
        CHECK(check_collapse(&t, &m, cm, leafs[l], &c1));
        CHECK(check_collapse(&s, &m, cm, leafs[l], &c2));
        CHECKF(fabs(c1 - c2) <= 1e-12 * c1, "ordered %.15f vs scrambled %.15f", c1, c2);
    }
    bvh_free(&t);
    bvh_free(&s);
    mesh_free(&m);
}

/* A caterpillar 20000 levels deep: inner node k has leaf k on the left and
 * the rest on the right. Collapse must not recurse. */
static void test_deep(void)
{
    const uint32_t n = 20000;
    mesh_t m;
    CHECK(mesh_row(n, 1, &m) == 0);
    bvh_t t;
    char err[256];
    CHECK(bvh_init(&t, 2 * n - 1, n, err, sizeof err) == 0);
    /* nodes: inner k at 2k (k < n-1), leaf k at 2k+1, last leaf at 2n-2 */
    for (uint32_t k = 0; k + 1 < n; k++) {
        bvh_node *in = &t.nodes[2 * k];
        in->parent = k ? 2 * (k - 1) : BVH_NONE;
        in->left = 2 * k + 1;
        in->right = 2 * k + 2;
        in->count = 0;
        bvh_node *lf = &t.nodes[2 * k + 1];
        lf->parent = 2 * k;
        lf->left = k;
        lf->right = BVH_NONE;
        lf->count = 1;
    }
    bvh_node *last = &t.nodes[2 * n - 2];
    last->parent = n >= 2 ? 2 * (n - 2) : BVH_NONE;
    last->left = n - 1;
    last->right = BVH_NONE;
    last->count = 1;
    /* reverse the triangle order so leaf ranges are not in DFS order */
    for (uint32_t k = 0; k < n; k++)
        t.tris[k] = k;
    for (uint32_t k = 0; k < n; k++) {
        bvh_node *nd = &t.nodes[k + 1 < n ? 2 * k + 1 : 2 * n - 2];
        nd->left = n - 1 - k;
        t.tris[n - 1 - k] = k;
    }
    t.nnodes = 2 * n - 1;
    t.root = 0;
    bvh_refit_all(&t, &m);
    CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
    CHECK(bvh_depth(&t) == n);
    CHECK(check_collapse(&t, &m, BVH_COST_DEFAULT, 1, NULL));
    CHECK(check_collapse(&t, &m, (bvh_cost_model){4, 1}, 4, NULL));
    bvh_t c;
    CHECK(bvh_copy(&c, &t, err, sizeof err) == 0);
    CHECK(bvh_collapse(&c, &m, (bvh_cost_model){100, 1}, 2, err, sizeof err) == 0);
    CHECK(bvh_validate(&c, &m, err, sizeof err) == 0);
    CHECK(bvh_leaves(&c) < n);
    bvh_free(&c);
    bvh_free(&t);
    mesh_free(&m);
}

static void test_armadillo(void)
{
    const char *path = test_scene("armadillo.obj");
    if (!path)
        SKIP("armadillo.obj not present");
    mesh_t m;
    char err[256];
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s", err);
    bvh_t t;
    CHECK(build(&m, BVH_BUILD_SAH_BINNED, 1, &t) == 0);
    double c;
    int ok = check_collapse(&t, &m, BVH_COST_DEFAULT, 8, &c);
    double before = bvh_cost(&t, BVH_COST_DEFAULT);
    bvh_free(&t);
    mesh_free(&m);
    CHECK(ok);
    CHECKF(c <= before, "cost %.4f -> %.4f", before, c);
}

static const test_case cases[] = {
    {"collapse_hand_four", test_hand_four},
    {"collapse_hand_two", test_hand_two},
    {"collapse_bad_args", test_bad_args},
    {"collapse_built_trees", test_built_trees},
    {"collapse_merges_idempotent", test_merges_and_idempotent},
    {"collapse_big_leaves_kept", test_big_leaves_kept},
    {"collapse_scrambled", test_scrambled},
    {"collapse_deep", test_deep},
    {"collapse_armadillo", test_armadillo},
    {NULL, NULL},
};

TEST_MAIN(cases)
