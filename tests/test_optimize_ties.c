/* test_optimize_ties.c - how the optimizer breaks ties between choices of
 * equal cost (the insertion search in core/optimize_search.c, the treelet
 * program in core/optimize_rotate.c): identical boxes must not pile up into
 * chains, and the tie rules must not cost anything (the search still returns
 * a minimum, the treelet optimum is unchanged, the optimized tree is valid and
 * its cost is an exact recount, the same seed gives the same tree). Cases
 * that run the optimizer run with threads = 1 and (the "_t2" ones) 2. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "bvh.h"
#include "err.h"
#include "gen.h"
#include "mesh.h"
#include "optimize.h"
#include "optimize_internal.h"
#include "test_opt_util.h"
#include "testlib.h"

/* n copies of the triangle (0,0,0), (1,0,0), (0,1,0), plus `far` triangles
 * far from it (at x = 10 + i). */
static int make_copies(mesh_t *m, uint32_t n, uint32_t far)
{
    uint32_t nt = n + far;
    double *v = malloc((size_t)nt * 9 * sizeof *v);
    uint32_t *idx = malloc((size_t)nt * 3 * sizeof *idx);
    if (!v || !idx) {
        free(v);
        free(idx);
        return -1;
    }
    for (uint32_t i = 0; i < nt; i++) {
        double x = i < n ? 0 : 10.0 + (i - n);
        double p[9] = {x, 0, 0, x + 1, 0, 0, x, 1, 0};
        memcpy(&v[9 * (size_t)i], p, sizeof p);
        for (int k = 0; k < 3; k++)
            idx[3 * (size_t)i + (size_t)k] = 3 * i + (uint32_t)k;
    }
    char err[256];
    int rc = mesh_from_doubles(v, 3 * nt, idx, nt, m, err, sizeof err);
    free(v);
    free(idx);
    if (rc)
        fprintf(stderr, "mesh_from_doubles: %s\n", err);
    return rc;
}

static int make_gen(mesh_t *m, const char *kind, uint32_t n, uint64_t seed)
{
    gen_mesh g;
    char err[256];
    if (gen_scene(kind, n, seed, &g, err, sizeof err)) {
        fprintf(stderr, "gen_scene: %s\n", err);
        return -1;
    }
    int rc = gen_to_mesh(&g, m, err, sizeof err);
    gen_free(&g);
    return rc;
}

static int build(const mesh_t *m, bvh_t *t)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.max_leaf = 1;
    char err[256];
    return bvh_build(m, &o, t, err, sizeof err);
}

static opt_params quiet(uint64_t iters, uint64_t seed)
{
    opt_params p;
    opt_params_default(&p);
    p.method = OPT_INSERTION;
    p.max_iterations = iters;
    p.time_limit_s = 0;
    p.target_cost = 0;
    p.epsilon = 0;
    p.seed = seed;
    p.threads = g_threads;
    return p;
}

static double log2u(uint32_t n) { return log((double)n) / log(2.0); }

/* ---- the search on its own ---- */

/* Builds a tree of n identical leaves by n - 1 searches, each new leaf made
 * the sibling of the node the search returns (what the insertion move does).
 * Every place in such a tree costs the same, so the shape is the tie rule's
 * alone. Keeping the first tie found (the root) makes a chain of depth n; the
 * coin-flip walk ends at a leaf of depth d with probability 2^-d, which keeps
 * the tree within a few levels of log2 n (n = 2048: depth 15 for each of
 * these seeds, counting the root as 1). The bound asserted, log2 n + 8 = 19,
 * leaves room for other seeds but fails for any rule that lets a chain grow
 * even as ~n / 100. */
static void test_search_fills_evenly(void)
{
    const uint32_t n = 2048;
    mesh_t m;
    CHECK(make_copies(&m, n, 0) == 0);
    float lo[3], hi[3];
    mesh_tri_bounds(&m, 0, lo, hi);
    for (uint64_t seed = 1; seed <= 3; seed++) {
        bvh_t t;
        char err[256];
        CHECK(bvh_init(&t, 2 * n - 1, n, err, sizeof err) == 0);
        for (uint32_t i = 0; i < n; i++) {
            t.tris[i] = i;
            t.nodes[i] = (bvh_node){{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, BVH_NONE, i,
                                    BVH_NONE, 1};
        }
        t.nnodes = n;
        t.root = 0;
        opt_params p = quiet(1, seed);
        opt_ctx c;
        memset(&c, 0, sizeof c);
        c.t = &t;
        c.p = &p;
        c.rng = seed;
        for (uint32_t i = 1; i < n; i++) {
            /* free leaf i joins the tree through new inner node q */
            uint32_t N = opt_search(&c, lo, hi), q = t.nnodes++;
            uint32_t pn = t.nodes[N].parent;
            t.nodes[q] = (bvh_node){{lo[0], lo[1], lo[2]}, {hi[0], hi[1], hi[2]}, pn, N, i, 0};
            t.nodes[N].parent = q;
            t.nodes[i].parent = q;
            if (pn == BVH_NONE)
                t.root = q;
            else if (t.nodes[pn].left == N)
                t.nodes[pn].left = q;
            else
                t.nodes[pn].right = q;
        }
        opt_search_free(&c);
        CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
        uint32_t d = bvh_depth(&t);
        CHECKF(d <= (uint32_t)ceil(log2u(n)) + 8, "seed %llu: depth %u for %u identical leaves",
               (unsigned long long)seed, d, n);
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* Cost of placing box I next to node n (brute force, as in test_optimize.c). */
static double place_cost(const bvh_t *t, uint32_t n, const float lo[3], const float hi[3])
{
    double cost = aabb_union_area(t->nodes[n].lo, t->nodes[n].hi, lo, hi);
    for (uint32_t a = t->nodes[n].parent; a != BVH_NONE; a = t->nodes[a].parent)
        cost += aabb_union_area(t->nodes[a].lo, t->nodes[a].hi, lo, hi) -
                aabb_area(t->nodes[a].lo, t->nodes[a].hi);
    return cost;
}

/* The walk only takes exact ties: on optimized trees full of identical boxes
 * the place returned still has the least cost over all nodes, for boxes equal
 * to a duplicated triangle's (where the walk runs), inside it, and random. */
static void test_search_still_minimal(void)
{
    const char *kinds[] = {"duplicates", "degenerate_mix", "coplanar"};
    for (int k = 0; k < 3; k++) {
        mesh_t m;
        CHECK(make_gen(&m, kinds[k], 3000, 11 + (uint64_t)k) == 0);
        bvh_t t;
        CHECK(build(&m, &t) == 0);
        opt_params p = quiet(40, 3);
        opt_result r;
        char err[256];
        CHECKF(opt_run(&t, &m, &p, &r, err, sizeof err) == 0, "%s", err);
        opt_result_free(&r);
        opt_ctx c;
        memset(&c, 0, sizeof c);
        c.t = &t;
        c.p = &p;
        c.rng = 5;
        const bvh_node *root = &t.nodes[t.root];
        uint64_t st = 17 + (uint64_t)k;
        uint32_t walked = 0;
        for (int trial = 0; trial < 120; trial++) {
            float lo[3], hi[3];
            if (trial % 3 == 0) { /* a triangle's own box: ties where it is duplicated */
                mesh_tri_bounds(&m, (uint32_t)(test_rand(&st) % m.ntris), lo, hi);
            } else if (trial % 3 == 1) { /* inside a triangle's box */
                mesh_tri_bounds(&m, 0, lo, hi);
                for (int d = 0; d < 3; d++) {
                    float w = hi[d] - lo[d];
                    lo[d] += (float)(0.25 * w * test_randf(&st));
                    hi[d] -= (float)(0.25 * w * test_randf(&st));
                }
            } else {
                for (int d = 0; d < 3; d++) {
                    double ext = (double)root->hi[d] - root->lo[d];
                    lo[d] = (float)(root->lo[d] + ext * test_randf(&st));
                    hi[d] = (float)(lo[d] + 0.3 * ext * test_randf(&st));
                }
            }
            uint32_t got = opt_search(&c, lo, hi);
            double best = INFINITY;
            for (uint32_t n = 0; n < t.nnodes; n++) {
                double v = place_cost(&t, n, lo, hi);
                if (v < best)
                    best = v;
            }
            double gotc = place_cost(&t, got, lo, hi);
            CHECKF(gotc <= best * (1 + 1e-12), "%s trial %d: search %.17g, brute force %.17g",
                   kinds[k], trial, gotc, best);
            walked += trial % 3 == 0 && bvh_is_leaf(&t.nodes[got]);
        }
        /* the duplicated boxes do send the search down to a leaf */
        if (k == 0)
            CHECKF(walked > 20, "only %u of 40 duplicate boxes placed at a leaf", walked);
        opt_search_free(&c);
        bvh_free(&t);
        mesh_free(&m);
    }
}

/* ---- whole runs ---- */

/* gen_duplicates meshes (one triangle ~90 % of the time, a second one ~9 %,
 * a few others) through the default insertion optimizer: the tree stays
 * valid, its cost is an exact recount, no worse than the input, and the tree
 * stays shallow. Depths measured for these four runs: 23-37, i.e. 2.1-3.1
 * log2 n (keeping the first tie found instead: 122-207, 11-17 log2 n, and
 * growing with the batches run). The bound asserted is 5 log2 n (55 and 60).
 * The removals move whole subtrees and the climb back (optimize_insert.c)
 * sizes a subtree by one path, so this is a measured bound with margin, not a
 * proof. */
static void test_runs_stay_shallow(void)
{
    const uint32_t sizes[2] = {2000, 4000};
    for (int k = 0; k < 2; k++) {
        mesh_t m;
        CHECK(make_gen(&m, "duplicates", sizes[k], 21 + (uint64_t)k) == 0);
        for (uint64_t seed = 1; seed <= 2; seed++) {
            bvh_t t;
            CHECK(build(&m, &t) == 0);
            opt_params p = quiet(150, seed);
            p.check_every = 25;
            opt_result r;
            char err[256];
            CHECKF(opt_run(&t, &m, &p, &r, err, sizeof err) == 0, "%s", err);
            CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
            CHECK(bvh_cost(&t, p.cost) == r.cost);
            CHECK(r.cost <= r.initial_cost);
            CHECK(r.max_drift < 1e-9);
            uint32_t d = bvh_depth(&t);
            double lim = 5 * log2u(m.ntris);
            CHECKF(d <= lim, "%u triangles, seed %llu: depth %u > %.1f", m.ntris,
                   (unsigned long long)seed, d, lim);
            opt_result_free(&r);
            bvh_free(&t);
        }
        mesh_free(&m);
    }
}

/* The walk draws from the run's random state: same seed, same tree. */
static void test_same_seed_same_tree(void)
{
    mesh_t m;
    CHECK(make_gen(&m, "duplicates", 3000, 31) == 0);
    bvh_t a, b;
    CHECK(build(&m, &a) == 0);
    CHECK(build(&m, &b) == 0);
    opt_params p = quiet(60, 9);
    opt_result ra, rb;
    char err[256];
    CHECKF(opt_run(&a, &m, &p, &ra, err, sizeof err) == 0, "%s", err);
    CHECKF(opt_run(&b, &m, &p, &rb, err, sizeof err) == 0, "%s", err);
    CHECK(ra.cost == rb.cost);
    CHECK(a.nnodes == b.nnodes && a.root == b.root);
    CHECK(memcmp(a.nodes, b.nodes, a.nnodes * sizeof *a.nodes) == 0);
    opt_result_free(&ra);
    opt_result_free(&rb);
    bvh_free(&a);
    bvh_free(&b);
    mesh_free(&m);
}

/* ---- treelets ---- */

/* A 7-leaf caterpillar: six identical triangles and, at the bottom, one far
 * away, so every inner box spans both. Restructuring must lift the far one
 * to the root (a strict gain); the six copies then cost the same in any
 * shape, and of those the program must pick a lowest one: depth 1 + 1 +
 * ceil(log2 6) = 5 counting the root, where keeping the first split tried
 * (one leaf against the rest) gives a chain of depth 7. */
static void test_treelet_ties_balanced(void)
{
    mesh_t m;
    CHECK(make_copies(&m, 6, 1) == 0);
    const uint32_t n = 7;
    bvh_t t;
    char err[256];
    CHECK(test_chain_tree(&t, &m, 0, err, sizeof err) == 0);
    CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
    CHECK(bvh_depth(&t) == n);

    opt_params p = quiet(1, 1);
    opt_ctx c;
    memset(&c, 0, sizeof c);
    c.t = &t;
    c.p = &p;
    bvh_cost_sums(&t, &c.inner, &c.leaf);
    CHECK(opt_treelet_at(&c, t.root, 7) == 1);
    CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
    double inner, leaf;
    bvh_cost_sums(&t, &inner, &leaf);
    CHECKF(fabs(inner - c.inner) <= 1e-12 * inner, "incremental %.17g, recount %.17g", c.inner,
           inner);
    /* the optimum: root box + five inner nodes of the copies' box */
    float lo[3], hi[3];
    mesh_tri_bounds(&m, 0, lo, hi);
    double want = aabb_area(t.nodes[t.root].lo, t.nodes[t.root].hi) + 5 * aabb_area(lo, hi);
    CHECKF(fabs(inner - want) <= 1e-12 * want, "inner sum %.17g, optimum %.17g", inner, want);
    CHECKF(bvh_depth(&t) == 5, "depth %u after restructuring", bvh_depth(&t));
    free(c.log);
    bvh_free(&t);
    mesh_free(&m);
}

BOTH(test_search_still_minimal)
BOTH(test_runs_stay_shallow)
BOTH(test_same_seed_same_tree)

static const test_case cases[] = {
    {"search_fills_evenly", test_search_fills_evenly},
    {"search_still_minimal", test_search_still_minimal_t1},
    {"search_still_minimal_t2", test_search_still_minimal_t2},
    {"runs_stay_shallow", test_runs_stay_shallow_t1},
    {"runs_stay_shallow_t2", test_runs_stay_shallow_t2},
    {"same_seed_same_tree", test_same_seed_same_tree_t1},
    {"same_seed_same_tree_t2", test_same_seed_same_tree_t2},
    {"treelet_ties_balanced", test_treelet_ties_balanced},
    {NULL, NULL},
};

TEST_MAIN(cases)
