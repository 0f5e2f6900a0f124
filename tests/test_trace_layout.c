/* test_trace_layout.c - traversal layouts built in part (trace.h,
 * TRACE_LAYOUT_*): every subset of the wide trees gives every public walk
 * the hits of brute force and of the full layout, a walk whose tree is absent
 * runs exactly the documented narrower walk (same hits and the same work
 * counters as that walk on the full layout), trace_walk_kind names it, and
 * the arrays not asked for are not allocated. */
#include <string.h>

#include "aabb.h"
#include "test_trace_util.h"

enum { W_BIN, W_STACKLESS, W_BVH4, W_BVH8, W_FAST, W_COUNT };

/* Walk w of tb on r, closest (any_hit 0) or any hit; counters into *c. */
static int run_walk(const trace_bvh *tb, int w, int any_hit, const trace_ray *r, trace_hit *h,
                    trace_counters *c)
{
    switch (w) {
    case W_BIN:
        return any_hit ? trace_occluded(tb, r, h, c) : trace_closest(tb, r, h, c);
    case W_STACKLESS:
        return any_hit ? trace_occluded_stackless(tb, r, h, c)
                       : trace_closest_stackless(tb, r, h, c);
    case W_BVH4:
        return any_hit ? trace_occluded_bvh4(tb, r, h, c) : trace_closest_bvh4(tb, r, h, c);
    case W_BVH8:
        return any_hit ? trace_occluded_bvh8(tb, r, h, c) : trace_closest_bvh8(tb, r, h, c);
    default:
        return any_hit ? trace_occluded4(tb, r, h, c) : trace_closest4(tb, r, h, c);
    }
}

/* The walk of the FULL layout (the same tree built with TRACE_LAYOUT_ALL)
 * that walk w of layout part runs, per trace.h: the fast path is the 8-wide
 * walk when part has n8, else the 4-wide one; the 8-wide walk runs the
 * 4-wide one when part has no n8 or its 8-wide stack is too small, the
 * 4-wide walk the binary one when part has no n4. The full layout's 4-wide
 * walk falls back on its stack bound exactly as part's (the same tree). */
static int expected_walk(const trace_bvh *part, int w, int any_hit)
{
    if (w == W_FAST)
        w = part->n8 ? W_BVH8 : W_BVH4;
    if (w == W_BVH8) {
        int fits = any_hit ? part->stack8_any <= TRACE_STACK8_ANY
                           : part->stack8 <= 7 * TRACE_STACK8;
        if (part->n8 && fits)
            return W_BVH8;
        w = W_BVH4;
    }
    if (w == W_BVH4 && !part->n4)
        w = W_BIN;
    return w;
}

/* The name of walk w (an expected_walk result) on the full layout. */
static const char *walk_name(const trace_bvh *full, int w, int any_hit)
{
    if (w == W_BVH8)
        return "bvh8-avx2";
    if (w == W_BVH4 &&
        (any_hit ? full->stack4_any <= TRACE_STACK4_ANY : full->stack4 <= 3 * TRACE_STACK4))
        return trace_wide4_kind();
    return trace_walk_kind(full, 0, any_hit);
}

static const unsigned subsets[] = {
    TRACE_LAYOUT_BINARY,
    TRACE_LAYOUT_WIDE4,
    TRACE_LAYOUT_WIDE8,
    TRACE_LAYOUT_BINARY | TRACE_LAYOUT_WIDE4,
    TRACE_LAYOUT_BINARY | TRACE_LAYOUT_WIDE8,
    TRACE_LAYOUT_FAST,
    TRACE_LAYOUT_BINARY | TRACE_LAYOUT_FAST,
    TRACE_LAYOUT_WIDE4 | TRACE_LAYOUT_FAST,
    TRACE_LAYOUT_ALL,
    0, /* nothing asked for: the binary layout anyway */
};

/* Builds the layout of tree t with every subset and compares it with the
 * full layout on nrays random rays (fixed seed). */
static void compare_subsets(const mesh_t *m, const bvh_t *t, uint32_t nrays, uint64_t seed)
{
    char err[256];
    trace_bvh full;
    CHECKF(trace_bvh_build_layout(&full, t, m, TRACE_LAYOUT_ALL, err, sizeof err) == 0, "%s",
           err);
    int avx2 = trace_cpu_avx2();
    CHECK(full.n2 && full.n4 && (full.n8 != NULL) == avx2);
    for (size_t si = 0; si < sizeof subsets / sizeof subsets[0] && !test_failed(); si++) {
        unsigned f = subsets[si];
        trace_bvh tb;
        CHECKF(trace_bvh_build_layout(&tb, t, m, f, err, sizeof err) == 0, "flags %#x: %s", f,
               err);
        /* exactly the trees asked for (trace.h) */
        int fast = (f & TRACE_LAYOUT_FAST) != 0;
        int want8 = avx2 && (fast || (f & TRACE_LAYOUT_WIDE8));
        int deep8 = full.n8 &&
                    (full.stack8 > 7 * TRACE_STACK8 || full.stack8_any > TRACE_STACK8_ANY);
        int want4 = (f & TRACE_LAYOUT_WIDE4) || (fast && (!avx2 || deep8));
        CHECKF(tb.n2 && tb.tv && tb.tid && tb.parent2, "flags %#x: binary layout missing", f);
        CHECKF((tb.n4 != NULL) == want4 && (tb.p4 != NULL) == want4, "flags %#x: n4 %p", f,
               (void *)tb.n4);
        CHECKF((tb.n8 != NULL) == want8 && (tb.p8 != NULL) == want8, "flags %#x: n8 %p", f,
               (void *)tb.n8);
        CHECKF(want4 || (tb.n4count == 0 && tb.p4count == 0 && tb.depth4 == 0), "flags %#x", f);
        CHECKF(want8 || (tb.n8count == 0 && tb.p8count == 0 && tb.depth8 == 0), "flags %#x", f);
        /* what is built is identical to the full layout's copy */
        CHECK(tb.n2count == full.n2count && tb.ntris == full.ntris && tb.stack2 == full.stack2 &&
              !memcmp(tb.n2, full.n2, (size_t)tb.n2count * sizeof *tb.n2));
        CHECK(!want4 || (tb.n4count == full.n4count && tb.p4count == full.p4count &&
                         tb.stack4 == full.stack4 && tb.stack4_any == full.stack4_any));
        CHECK(!want8 || (tb.n8count == full.n8count && tb.p8count == full.p8count &&
                         tb.stack8 == full.stack8 && tb.stack8_any == full.stack8_any));
        size_t bytes = trace_bvh_bytes(&tb), all = trace_bvh_bytes(&full);
        CHECKF(bytes == all - (want4 ? 0 : full.n4count * sizeof(trace_node4) +
                                              full.p4count * sizeof(trace_tri4)) -
                                  (want8 ? 0 : full.n8count * sizeof(trace_node8) +
                                                  full.p8count * sizeof(trace_tri8)),
               "flags %#x: %zu bytes of %zu", f, bytes, all);
        /* the walk names: the wide one is that of the walk really run */
        for (int any = 0; any < 2; any++) {
            const char *k = trace_walk_kind(&tb, 1, any);
            const char *kw = walk_name(&full, expected_walk(&tb, W_FAST, any), any);
            CHECKF(!strcmp(k, kw), "flags %#x any %d: walk %s, expected %s", f, any, k, kw);
            CHECK(!strcmp(trace_walk_kind(&tb, 0, any), trace_walk_kind(&full, 0, any)));
        }
        /* fast layout: the fast path takes the same walk as with everything */
        if (fast)
            for (int any = 0; any < 2; any++)
                CHECKF(!strcmp(trace_walk_kind(&tb, 1, any), trace_walk_kind(&full, 1, any)),
                       "flags %#x any %d", f, any);
        cmp_stats cs = {0};
        uint64_t s = seed;
        int fail = 0;
        double sc = mesh_scale(m);
        for (uint32_t i = 0; i < nrays && !fail; i++) {
            trace_ray r;
            rand_ray(m, &s, sc, &r);
            /* against brute force, every walk of tb agreeing with each other */
            fail = check_ray(m, &tb, &r, sc, &cs);
            for (int w = 0; w < W_COUNT && !fail; w++)
                for (int any = 0; any < 2 && !fail; any++) {
                    trace_hit h, hw;
                    trace_counters c = {0}, cw = {0};
                    int got = run_walk(&tb, w, any, &r, &h, &c);
                    int ew = expected_walk(&tb, w, any);
                    int want = run_walk(&full, ew, any, &r, &hw, &cw);
                    if (got != want || (!any && !same_hit(&h, &hw)) ||
                        memcmp(&c, &cw, sizeof c)) {
                        snprintf(cs.msg, sizeof cs.msg,
                                 "flags %#x walk %d any %d ray %u: hit %d/%d tri %u/%u nodes "
                                 "%llu/%llu tris %llu/%llu",
                                 f, w, any, i, got, want, h.tri, hw.tri,
                                 (unsigned long long)c.nodes, (unsigned long long)cw.nodes,
                                 (unsigned long long)c.tris, (unsigned long long)cw.tris);
                        fail = 1;
                    }
                }
        }
        trace_bvh_free(&tb);
        CHECKF(!fail, "%s", cs.msg);
    }
    trace_bvh_free(&full);
}

static void t_subsets_sphere(void)
{
    mesh_t m;
    const double c[3] = {0.2, -0.1, 0.3};
    CHECK(mk_sphere(&m, 40, 30, c, 1.0) == 0);
    for (uint32_t leaf = 1; leaf <= 8 && !test_failed(); leaf *= 8) {
        bvh_t t;
        bvh_build_opts o;
        bvh_build_opts_default(&o);
        o.max_leaf = leaf;
        char err[256];
        CHECKF(bvh_build(&m, &o, &t, err, sizeof err) == 0, "%s", err);
        compare_subsets(&m, &t, 600, 11 + leaf);
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* compare_subsets on the binned SAH tree of a random soup of n triangles. */
static void subsets_on_soup(uint32_t n, uint64_t seed, double size, uint32_t nrays,
                            uint64_t ray_seed)
{
    mesh_t m;
    CHECK(mk_soup(&m, n, seed, size) == 0);
    bvh_t t;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    char err[256];
    CHECKF(bvh_build(&m, &o, &t, err, sizeof err) == 0, "%s", err);
    compare_subsets(&m, &t, nrays, ray_seed);
    bvh_free(&t);
    mesh_free(&m);
}

static void t_subsets_soup(void) { subsets_on_soup(3000, 5, 0.2, 600, 23); }

/* One triangle: the root is a leaf in every layout. */
static void t_subsets_single_leaf(void) { subsets_on_soup(1, 9, 0.5, 200, 3); }

/* A spine of k nodes, each with the next spine node as its LEFT child and a
 * pair of one-triangle leaves as its right one: every wide node has its
 * spine child first, so the any-hit wide walks keep one entry per wide
 * level and, for k = 1000, exceed their fixed stacks. FAST must then build
 * the 4-wide tree as well on AVX2 (the 8-wide any-hit walk falls back to it).
 * Random soup, 2k + 2 triangles. */
static void t_subsets_deep_spine(void)
{
    mesh_t m;
    bvh_t t;
    char err[256];
    CHECKF(mk_spine(1000, 1, 1077, &m, &t, err, sizeof err) == 0, "%s", err);
    trace_bvh full;
    CHECKF(trace_bvh_build(&full, &t, &m, err, sizeof err) == 0, "%s", err);
    CHECKF(full.stack4_any > TRACE_STACK4_ANY, "4-wide any-hit bound %u", full.stack4_any);
    CHECKF(!full.n8 || full.stack8_any > TRACE_STACK8_ANY, "8-wide any-hit bound %u",
           full.stack8_any);
    trace_bvh_free(&full);
    compare_subsets(&m, &t, 300, 41);
    bvh_free(&t);
    mesh_free(&m);
}

static double slot_area(const trace_node2 *n, int k)
{
    float lo[3], hi[3];
    for (int a = 0; a < 3; a++)
        lo[a] = n->lo[a][k], hi[a] = n->hi[a][k];
    return aabb_area(lo, hi);
}

/* Binary slot order (trace_layout.c, slot_swap): the child with the smaller
 * box is slot 0 whatever the tree's own order, so a tree and its mirror
 * (every node's children swapped) give the same binary layout; both trace
 * like brute force in every layout subset (the wide builds undo the swap).
 * The soup's boxes are all distinct, so no node keeps its order by a tie. */
static void t_slot_order(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 400, 31, 0.3) == 0);
    bvh_t t, mt;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    char err[256];
    CHECKF(bvh_build(&m, &o, &t, err, sizeof err) == 0, "%s", err);
    CHECKF(bvh_build(&m, &o, &mt, err, sizeof err) == 0, "%s", err);
    for (uint32_t i = 0; i < mt.nnodes; i++)
        if (!bvh_is_leaf(&mt.nodes[i])) {
            uint32_t l = mt.nodes[i].left;
            mt.nodes[i].left = mt.nodes[i].right;
            mt.nodes[i].right = l;
        }
    trace_bvh a, b;
    CHECKF(trace_bvh_build(&a, &t, &m, err, sizeof err) == 0, "%s", err);
    CHECKF(trace_bvh_build(&b, &mt, &m, err, sizeof err) == 0, "%s", err);
    int smaller_first = 1;
    for (uint32_t i = 0; i < a.n2count; i++)
        smaller_first &= slot_area(&a.n2[i], 0) <= slot_area(&a.n2[i], 1);
    CHECK(smaller_first && a.n2count > 100);
    CHECK(a.n2count == b.n2count && a.ntris == b.ntris && a.root_ref == b.root_ref);
    CHECK(!memcmp(a.n2, b.n2, a.n2count * sizeof *a.n2) &&
          !memcmp(a.tid, b.tid, a.ntris * sizeof *a.tid));
    trace_bvh_free(&a);
    trace_bvh_free(&b);
    compare_subsets(&m, &t, 300, 51);
    if (!test_failed())
        compare_subsets(&m, &mt, 300, 52);
    bvh_free(&t);
    bvh_free(&mt);
    mesh_free(&m);
}

/* A leaf smaller than its inner sibling goes first: the root of three
 * triangles, a large pair on the tree's left and a small one on its right. */
static void t_slot_order_leaf_first(void)
{
    const double v[27] = {-4, -4, 0, 4, -4, 0, -4, 4, 0, /* large pair, left */
                          -4, 4, 0, 4, -4, 0, 4, 4, 0,
                          0, 0, 1, 0.1, 0, 1, 0, 0.1, 1}; /* small, right */
    const uint32_t idx[9] = {0, 1, 2, 3, 4, 5, 6, 7, 8};
    mesh_t m;
    char err[256];
    CHECKF(mesh_from_doubles(v, 9, idx, 3, &m, err, sizeof err) == 0, "%s", err);
    bvh_t t;
    CHECKF(bvh_init(&t, 5, 3, err, sizeof err) == 0, "%s", err);
    for (uint32_t i = 0; i < 3; i++)
        t.tris[i] = i;
    bvh_node *n = t.nodes;
    n[0] = (bvh_node){{0}, {0}, BVH_NONE, 1, 4, 0};
    n[1] = (bvh_node){{0}, {0}, 0, 2, 3, 0};
    n[2] = (bvh_node){{0}, {0}, 1, 0, BVH_NONE, 1};
    n[3] = (bvh_node){{0}, {0}, 1, 1, BVH_NONE, 1};
    n[4] = (bvh_node){{0}, {0}, 0, 2, BVH_NONE, 1};
    /* boxes in the mesh frame: of the triangles below each node */
    const uint32_t first[5] = {0, 0, 0, 1, 2}, count[5] = {3, 2, 1, 1, 1};
    for (int i = 0; i < 5; i++)
        for (int a = 0; a < 3; a++) {
            n[i].lo[a] = INFINITY, n[i].hi[a] = -INFINITY;
            for (uint32_t j = 3 * first[i]; j < 3 * (first[i] + count[i]); j++) {
                float x = m.pos[3 * (size_t)m.idx[j] + (size_t)a];
                n[i].lo[a] = x < n[i].lo[a] ? x : n[i].lo[a];
                n[i].hi[a] = x > n[i].hi[a] ? x : n[i].hi[a];
            }
        }
    t.nnodes = 5;
    t.root = 0;
    CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
    trace_bvh tb;
    CHECKF(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0, "%s", err);
    CHECK(tb.n2count == 2 && tb.n2[0].ref[0] == (TRACE_LEAF | 0) && tb.n2[0].cnt[0] == 1 &&
          tb.tid[0] == 2 && tb.n2[0].ref[1] == 1);
    /* straight down through the small triangle onto the large pair */
    trace_ray r = {{0.02f, 0.02f, 5}, {0, 0, -1}, INFINITY};
    for (int k = 0; k < 3; k++)
        r.o[k] -= (float)m.offset[k];
    trace_hit h;
    trace_counters c = {0};
    CHECK(trace_closest(&tb, &r, &h, NULL) && h.tri == 2);
    CHECK(trace_occluded(&tb, &r, &h, &c) && c.tris == 1); /* the small one, first */
    cmp_stats cs = {0};
    CHECKF(!check_rand_rays(&m, &tb, 7, 300, &cs), "%s", cs.msg);
    trace_bvh_free(&tb);
    compare_subsets(&m, &t, 200, 61);
    bvh_free(&t);
    mesh_free(&m);
}

/* Unknown flag bits are refused, *out zeroed; a freed layout is a miss for
 * every walk (n2 NULL), never a crash. */
static void t_bad_flags(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 50, 2, 0.3) == 0);
    bvh_t t;
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    char err[256] = "";
    CHECKF(bvh_build(&m, &o, &t, err, sizeof err) == 0, "%s", err);
    trace_bvh tb;
    memset(&tb, 0xab, sizeof tb);
    CHECK(trace_bvh_build_layout(&tb, &t, &m, 1u << 7, err, sizeof err) == BVH_EINVAL && err[0]);
    CHECK(!tb.n2 && !tb.n4 && !tb.n8 && !tb.tv);
    CHECK(trace_bvh_build_layout(&tb, &t, &m, TRACE_LAYOUT_FAST, err, sizeof err) == 0);
    trace_bvh_free(&tb);
    trace_ray r = {{0, 0, -5}, {0, 0, 1}, INFINITY};
    for (int w = 0; w < W_COUNT; w++)
        for (int any = 0; any < 2; any++) {
            trace_hit h;
            CHECK(run_walk(&tb, w, any, &r, &h, NULL) == 0 && h.tri == UINT32_MAX);
        }
    bvh_free(&t);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"subsets_sphere", t_subsets_sphere},
    {"subsets_soup", t_subsets_soup},
    {"subsets_single_leaf", t_subsets_single_leaf},
    {"subsets_deep_spine", t_subsets_deep_spine},
    {"slot_order", t_slot_order},
    {"slot_order_leaf_first", t_slot_order_leaf_first},
    {"bad_flags", t_bad_flags},
    {NULL, NULL},
};

TEST_MAIN(cases)
