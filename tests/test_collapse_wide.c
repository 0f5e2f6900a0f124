/* test_collapse_wide.c - the wide trees of the traversal layout (trace.h,
 * trace_collapse.c): the cost-optimal collapse is never worse than the greedy
 * one in the wide cost (trace_bvh_wide_cost), both are well-formed (every
 * stored triangle in exactly one pack lane, boxes containing their children
 * and triangles, depth-first node order, the stack bounds of trace.h), and
 * every walk over both gives the hits of the binary walk and of the
 * double-precision brute force, on random and coherent rays, hard cases
 * included (far offset, duplicates, deep chains, degenerate triangles). */
#include <string.h>

#include "gen.h"
#include "optimize.h"
#include "test_trace_util.h"

/* ---- structure ---- */

typedef struct wide_view {
    int width, lanes;
    uint32_t count, pcount, root_ref, root_cnt, depth, stack, stack_any;
} wide_view;

static int view_of(const trace_bvh *tb, int width, wide_view *v)
{
    if (width == 8 ? !tb->n8 : !tb->n4)
        return 0;
    v->width = v->lanes = width;
    v->count = width == 8 ? tb->n8count : tb->n4count;
    v->pcount = width == 8 ? tb->p8count : tb->p4count;
    v->root_ref = width == 8 ? tb->root8_ref : tb->root4_ref;
    v->root_cnt = width == 8 ? tb->root8_cnt : tb->root4_cnt;
    v->depth = width == 8 ? tb->depth8 : tb->depth4;
    v->stack = width == 8 ? tb->stack8 : tb->stack4;
    v->stack_any = width == 8 ? tb->stack8_any : tb->stack4_any;
    return 1;
}

static void slot_box(const trace_bvh *tb, int width, uint32_t i, int k, float b[6], uint32_t *ref,
                     uint32_t *cnt)
{
    for (int a = 0; a < 3; a++) {
        b[a] = width == 8 ? tb->n8[i].lo[a][k] : tb->n4[i].lo[a][k];
        b[3 + a] = width == 8 ? tb->n8[i].hi[a][k] : tb->n4[i].hi[a][k];
    }
    *ref = width == 8 ? tb->n8[i].ref[k] : tb->n4[i].ref[k];
    *cnt = width == 8 ? tb->n8[i].cnt[k] : tb->n4[i].cnt[k];
}

static int inside(const float in[6], const float out[6])
{
    for (int a = 0; a < 3; a++)
        if (!(in[a] >= out[a] && in[3 + a] <= out[3 + a]))
            return 0;
    return 1;
}

/* Pack p's lane l: vertex coordinates and id. */
static void pack_lane(const trace_bvh *tb, int lanes, uint32_t p, int l, float v[9], uint32_t *id)
{
    for (int j = 0; j < 3; j++)
        for (int a = 0; a < 3; a++)
            v[3 * j + a] = lanes == 8 ? tb->p8[p].v[j][a][l] : tb->p4[p].v[j][a][l];
    *id = lanes == 8 ? tb->p8[p].id[l] : tb->p4[p].id[l];
}

typedef struct walk_state {
    unsigned char *node_seen, *pack_seen, *tri_seen;
    uint32_t max_closest, max_any;
    char msg[200];
} walk_state;

/* A leaf: its packs unused so far, lanes [0, cnt) real triangles inside box,
 * the rest empty (id UINT32_MAX, NaN vertices). */
static int check_leaf(const trace_bvh *tb, const wide_view *v, uint32_t ref, uint32_t cnt,
                      const float box[6], const trace_bvh *bin, walk_state *ws)
{
    uint32_t first = ref & ~TRACE_LEAF, np = (cnt + (uint32_t)v->lanes - 1) / (uint32_t)v->lanes;
    if (!cnt)
        return 0;
    if ((uint64_t)first + np > v->pcount) {
        snprintf(ws->msg, sizeof ws->msg, "leaf packs %u+%u of %u", first, np, v->pcount);
        return -1;
    }
    for (uint32_t p = first; p < first + np; p++) {
        if (ws->pack_seen[p]++) {
            snprintf(ws->msg, sizeof ws->msg, "pack %u in two leaves", p);
            return -1;
        }
        for (int l = 0; l < v->lanes; l++) {
            float vv[9];
            uint32_t id;
            pack_lane(tb, v->lanes, p, l, vv, &id);
            int used = (p - first) * (uint32_t)v->lanes + (uint32_t)l < cnt;
            if (!used) {
                if (id != UINT32_MAX || !isnan(vv[0])) {
                    snprintf(ws->msg, sizeof ws->msg, "pack %u lane %d unused but id %u", p, l, id);
                    return -1;
                }
                continue;
            }
            if (id >= (uint32_t)bin->ntris + bin->degenerate || ws->tri_seen[id]++) {
                snprintf(ws->msg, sizeof ws->msg, "triangle %u twice or out of range", id);
                return -1;
            }
            for (int j = 0; j < 3; j++)
                for (int a = 0; a < 3; a++)
                    if (!(vv[3 * j + a] >= box[a] && vv[3 * j + a] <= box[3 + a])) {
                        snprintf(ws->msg, sizeof ws->msg, "triangle %u outside its leaf box", id);
                        return -1;
                    }
        }
    }
    return 0;
}

/* Depth-first check from node i (box: its own), carrying the closest-hit
 * and any-hit stack entries accumulated above it (trace.h's bounds). */
static int check_node(const trace_bvh *tb, const wide_view *v, uint32_t i, const float box[6],
                      uint32_t depth, uint32_t acc, uint32_t acc_any, walk_state *ws)
{
    if (i >= v->count || ws->node_seen[i]++) {
        snprintf(ws->msg, sizeof ws->msg, "node %u out of range or reached twice", i);
        return -1;
    }
    if (depth > v->depth) {
        snprintf(ws->msg, sizeof ws->msg, "node %u at depth %u > %u", i, depth, v->depth);
        return -1;
    }
    int nused = 0, ninner = 0, last = -1;
    for (int k = 0; k < v->width; k++) {
        float b[6];
        uint32_t ref, cnt;
        slot_box(tb, v->width, i, k, b, &ref, &cnt);
        if (b[0] > b[3])
            continue;
        nused++, last = k;
        ninner += !(ref & TRACE_LEAF);
    }
    uint32_t push = v->width == 4 ? (uint32_t)(nused ? nused - 1 : 0)
                                  : (uint32_t)(ninner ? ninner - 1 : 0);
    if (acc + push > ws->max_closest)
        ws->max_closest = acc + push;
    if (acc_any > ws->max_any)
        ws->max_any = acc_any;
    for (int k = 0; k < v->width; k++) {
        float b[6];
        uint32_t ref, cnt;
        slot_box(tb, v->width, i, k, b, &ref, &cnt);
        if (b[0] > b[3]) {
            if (b[0] != INFINITY || ref != TRACE_LEAF || cnt) {
                snprintf(ws->msg, sizeof ws->msg, "node %u slot %d: unused slot not empty", i, k);
                return -1;
            }
            continue;
        }
        if (!inside(b, box)) {
            snprintf(ws->msg, sizeof ws->msg, "node %u slot %d: box outside its node's", i, k);
            return -1;
        }
        if (ref & TRACE_LEAF) {
            if (check_leaf(tb, v, ref, cnt, b, tb, ws))
                return -1;
        } else if (ref <= i) {
            snprintf(ws->msg, sizeof ws->msg, "node %u child %u not after it", i, ref);
            return -1;
        } else if (check_node(tb, v, ref, b, depth + 1, acc + push, acc_any + (k < last), ws)) {
            return -1;
        }
    }
    return 0;
}

/* The width-wide tree of tb is well-formed; returns 0 or -1 with msg. */
static int check_wide(const trace_bvh *tb, int width, char *msg, size_t len)
{
    wide_view v;
    if (!view_of(tb, width, &v))
        return 0;
    walk_state ws;
    memset(&ws, 0, sizeof ws);
    ws.node_seen = calloc(v.count + 1, 1);
    ws.pack_seen = calloc(v.pcount + 1, 1);
    ws.tri_seen = calloc((size_t)tb->ntris + tb->degenerate + 1, 1);
    int rc = -1;
    if (!ws.node_seen || !ws.pack_seen || !ws.tri_seen) {
        snprintf(ws.msg, sizeof ws.msg, "out of memory");
        goto out;
    }
    float root[6];
    memcpy(root, tb->root_box, sizeof root);
    if (v.root_ref & TRACE_LEAF) {
        if (v.count || check_leaf(tb, &v, v.root_ref, v.root_cnt, root, tb, &ws))
            goto out;
    } else if (v.root_ref != 0 || check_node(tb, &v, 0, root, 1, 0, 0, &ws)) {
        goto out;
    }
    for (uint32_t i = 0; i < v.count; i++)
        if (!ws.node_seen[i]) {
            snprintf(ws.msg, sizeof ws.msg, "node %u of %u never reached", i, v.count);
            goto out;
        }
    for (uint32_t p = 0; p < v.pcount; p++)
        if (!ws.pack_seen[p]) {
            snprintf(ws.msg, sizeof ws.msg, "pack %u of %u in no leaf", p, v.pcount);
            goto out;
        }
    uint32_t seen = 0;
    for (uint32_t i = 0; i < tb->ntris; i++)
        seen += ws.tri_seen[tb->tid[i]] == 1;
    if (seen != tb->ntris) {
        snprintf(ws.msg, sizeof ws.msg, "%u of %u stored triangles in a pack", seen, tb->ntris);
        goto out;
    }
    if (ws.max_closest != v.stack || ws.max_any != v.stack_any) {
        snprintf(ws.msg, sizeof ws.msg, "stack bounds %u/%u, recomputed %u/%u", v.stack,
                 v.stack_any, ws.max_closest, ws.max_any);
        goto out;
    }
    rc = 0;
out:
    if (rc)
        snprintf(msg, len, "%d-wide: %s", width, ws.msg);
    free(ws.node_seen);
    free(ws.pack_seen);
    free(ws.tri_seen);
    return rc;
}

/* ---- trees ---- */

/* A random tree over m's triangles (fixed seed): leaves of 1..3 triangles in
 * random order, random splits. */
static int mk_random_tree(const mesh_t *m, uint64_t seed, bvh_t *t, char *err, size_t errlen)
{
    uint32_t n = m->ntris, nleaves = 0;
    uint32_t *perm = malloc((size_t)n * sizeof *perm), *lf = malloc((size_t)n * sizeof *lf);
    if (!perm || !lf || bvh_init(t, 2 * n - 1, n, err, errlen)) {
        free(perm);
        free(lf);
        return -1;
    }
    for (uint32_t i = 0; i < n; i++)
        perm[i] = i;
    for (uint32_t i = n; i > 1; i--) {
        uint32_t j = (uint32_t)(test_rand(&seed) % i), x = perm[i - 1];
        perm[i - 1] = perm[j];
        perm[j] = x;
    }
    memcpy(t->tris, perm, (size_t)n * sizeof *perm);
    for (uint32_t i = 0; i < n;) { /* leaf nodes first: node k is leaf k */
        uint32_t c = 1 + (uint32_t)(test_rand(&seed) % 3);
        if (c > n - i)
            c = n - i;
        lf[nleaves] = nleaves;
        t->nodes[nleaves] = (bvh_node){.left = i, .right = BVH_NONE, .count = c};
        nleaves++;
        i += c;
    }
    /* join random pairs of the live subtrees until one is left */
    uint32_t live = nleaves, next = nleaves;
    while (live > 1) {
        uint32_t a = (uint32_t)(test_rand(&seed) % live);
        uint32_t ia = lf[a];
        lf[a] = lf[--live];
        uint32_t b = (uint32_t)(test_rand(&seed) % live);
        uint32_t ib = lf[b];
        t->nodes[next] = (bvh_node){.left = ia, .right = ib, .count = 0, .parent = BVH_NONE};
        t->nodes[ia].parent = t->nodes[ib].parent = next;
        lf[b] = next++;
    }
    t->nnodes = next;
    t->root = lf[0];
    t->nodes[t->root].parent = BVH_NONE;
    free(perm);
    free(lf);
    bvh_refit_all(t, m);
    return bvh_validate(t, m, err, errlen) ? -1 : 0;
}

/* ---- the checks on one tree ---- */

/* Coherent rays: a 16 x 16 pinhole grid looking at the mesh centre from
 * outside, and the same from the centre outwards. */
static int check_grid_rays(const mesh_t *m, const trace_bvh *tb, cmp_stats *cs)
{
    double sc = mesh_scale(m);
    for (int view = 0; view < 2; view++)
        for (int y = 0; y < 16; y++)
            for (int x = 0; x < 16; x++) {
                trace_ray r;
                double dx = (x - 7.5) / 8.0, dy = (y - 7.5) / 8.0;
                r.o[0] = (float)(view ? 0.01 * sc : 0.3 * sc);
                r.o[1] = (float)(view ? -0.02 * sc : 0.2 * sc);
                r.o[2] = (float)(view ? 0.0 : -3.0 * sc);
                r.d[0] = (float)(view ? dx : dx * 0.4);
                r.d[1] = (float)(view ? dy : dy * 0.4);
                r.d[2] = 1.0f;
                r.tmax = INFINITY;
                if (check_ray(m, tb, &r, sc, cs))
                    return -1;
            }
    return 0;
}

/* Both collapses of tree t: wide cost DP <= greedy for each built width,
 * both well-formed, and every walk correct on both. */
static void check_tree(const char *what, const mesh_t *m, const bvh_t *t, uint32_t nrays)
{
    char err[256] = "";
    trace_bvh dp, gr;
    CHECKF(trace_bvh_build_layout(&dp, t, m, TRACE_LAYOUT_ALL, err, sizeof err) == 0, "%s: %s",
           what, err);
    CHECKF(trace_bvh_build_layout(&gr, t, m, TRACE_LAYOUT_ALL | TRACE_LAYOUT_GREEDY, err,
                                  sizeof err) == 0,
           "%s: %s", what, err);
    for (int width = 4; width <= 8; width += 4) {
        double cd = trace_bvh_wide_cost(&dp, width), cg = trace_bvh_wide_cost(&gr, width);
        if (width == 8 && !trace_cpu_avx2()) {
            CHECKF(isnan(cd) && isnan(cg), "%s: no 8-wide tree but cost %g", what, cd);
            continue;
        }
        CHECKF(cd >= 0 && cg >= 0, "%s: %d-wide costs %g %g", what, width, cd, cg);
        CHECKF(cd <= cg * (1 + 1e-12), "%s: %d-wide cost DP %.9g > greedy %.9g", what, width, cd,
               cg);
        CHECKF(check_wide(&dp, width, err, sizeof err) == 0, "%s: DP %s", what, err);
        CHECKF(check_wide(&gr, width, err, sizeof err) == 0, "%s: greedy %s", what, err);
    }
    CHECK(isnan(trace_bvh_wide_cost(&dp, 2)) && isnan(trace_bvh_wide_cost(&dp, 16)));
    for (int g = 0; g < 2; g++) {
        const trace_bvh *tb = g ? &gr : &dp;
        cmp_stats cs;
        memset(&cs, 0, sizeof cs);
        CHECKF(check_rand_rays(m, tb, 77 + (uint64_t)g, nrays, &cs) == 0, "%s %s: %s", what,
               g ? "greedy" : "DP", cs.msg);
        CHECKF(check_grid_rays(m, tb, &cs) == 0, "%s %s: %s", what, g ? "greedy" : "DP", cs.msg);
    }
    trace_bvh_free(&dp);
    trace_bvh_free(&gr);
}

/* The binned tree of m, and the same optimized (a few batches). */
static void check_built_and_optimized(const char *what, const mesh_t *m, uint32_t nrays)
{
    char err[256] = "", name[96];
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    o.max_leaf = 1;
    bvh_t t;
    CHECKF(bvh_build(m, &o, &t, err, sizeof err) == 0, "%s", err);
    snprintf(name, sizeof name, "%s binned", what);
    check_tree(name, m, &t, nrays);
    opt_params op;
    opt_params_default(&op);
    op.max_iterations = 30;
    op.time_limit_s = 0;
    op.seed = 3;
    opt_result r;
    if (!test_failed()) {
        CHECKF(opt_run(&t, m, &op, &r, err, sizeof err) == 0, "%s", err);
        opt_result_free(&r);
        snprintf(name, sizeof name, "%s optimized", what);
        check_tree(name, m, &t, nrays);
    }
    if (!test_failed()) {
        CHECKF(bvh_collapse(&t, m, BVH_COST_DEFAULT, 4, err, sizeof err) == 0, "%s", err);
        snprintf(name, sizeof name, "%s collapsed", what);
        check_tree(name, m, &t, nrays);
    }
    bvh_free(&t);
}

static void gen_case(const char *kind, uint32_t tris, uint32_t nrays)
{
    char err[256] = "";
    gen_mesh g;
    mesh_t m;
    CHECKF(gen_scene(kind, tris, 5, &g, err, sizeof err) == 0, "%s: %s", kind, err);
    CHECKF(gen_to_mesh(&g, &m, err, sizeof err) == 0, "%s: %s", kind, err);
    gen_free(&g);
    check_built_and_optimized(kind, &m, nrays);
    mesh_free(&m);
}

static void t_gen_sphere(void) { gen_case("sphere", 6000, 400); }
static void t_gen_soup(void) { gen_case("soup", 3000, 400); }
static void t_gen_far_offset(void) { gen_case("far_offset", 3000, 300); }
static void t_gen_duplicates(void) { gen_case("duplicates", 11000, 200); }
static void t_gen_degenerate(void) { gen_case("degenerate_mix", 3000, 300); }
static void t_gen_slivers(void) { gen_case("slivers", 3000, 300); }
static void t_gen_multiscale(void) { gen_case("multiscale", 3000, 300); }

static void t_random_trees(void)
{
    char err[256] = "";
    mesh_t m;
    CHECK(mk_soup(&m, 1500, 11, 0.08) == 0);
    for (uint64_t seed = 1; seed <= 6 && !test_failed(); seed++) {
        bvh_t t;
        CHECKF(mk_random_tree(&m, seed, &t, err, sizeof err) == 0, "%s", err);
        char name[64];
        snprintf(name, sizeof name, "random tree %llu", (unsigned long long)seed);
        check_tree(name, &m, &t, 150);
        bvh_free(&t);
    }
    mesh_free(&m);
}

/* Deep chains: a caterpillar of 3000 levels (both sides) and a spine whose
 * every node pushes. */
static void t_deep_chains(void)
{
    char err[256] = "";
    mesh_t m;
    CHECK(mk_soup(&m, 3000, 12, 0.05) == 0);
    for (int left = 0; left < 2 && !test_failed(); left++) {
        bvh_t t;
        CHECKF(test_chain_tree(&t, &m, left, err, sizeof err) == 0, "%s", err);
        check_tree(left ? "chain (leaf left)" : "chain (leaf right)", &m, &t, 150);
        bvh_free(&t);
    }
    mesh_free(&m);
    bvh_t t;
    CHECKF(mk_spine(400, 1, 9, &m, &t, err, sizeof err) == 0, "%s", err);
    check_tree("spine 400", &m, &t, 150);
    bvh_free(&t);
    mesh_free(&m);
}

/* The scenes of ../shared/scenes with hard cases, when present. */
static void t_scenes(void)
{
    static const char *names[] = {"bunny.obj", "hard_far_offset.obj", "hard_duplicate_10k.obj",
                                  "hard_degenerate_mix.obj", "hard_multiscale.obj"};
    int done = 0;
    for (size_t i = 0; i < sizeof names / sizeof names[0] && !test_failed(); i++) {
        const char *path = test_scene(names[i]);
        if (!path)
            continue;
        mesh_t m;
        char err[256] = "";
        CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s: %s", path,
               err);
        check_built_and_optimized(names[i], &m, 150);
        mesh_free(&m);
        done++;
    }
    if (!done)
        SKIP("no scenes");
}

/* A layout without wide trees has no wide cost; a one-leaf tree's wide
 * tree is one leaf. */
static void t_cost_api(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 5, 3, 0.5) == 0);
    bvh_t t;
    trace_bvh tb;
    char err[256];
    CHECK(bvh_init(&t, 1, 5, err, sizeof err) == 0);
    for (uint32_t i = 0; i < 5; i++)
        t.tris[i] = i;
    t.nodes[0] = (bvh_node){.left = 0, .right = BVH_NONE, .count = 5, .parent = BVH_NONE};
    t.nnodes = 1;
    t.root = 0;
    bvh_refit_all(&t, &m);
    CHECK(trace_bvh_build_layout(&tb, &t, &m, TRACE_LAYOUT_BINARY, err, sizeof err) == 0);
    CHECK(isnan(trace_bvh_wide_cost(&tb, 4)) && isnan(trace_bvh_wide_cost(&tb, 8)));
    trace_bvh_free(&tb);
    CHECK(trace_bvh_build_layout(&tb, &t, &m, TRACE_LAYOUT_WIDE4, err, sizeof err) == 0);
    double c = trace_bvh_wide_cost(&tb, 4);
    CHECKF(tb.n4count == 0 && (tb.root4_ref & TRACE_LEAF) && tb.root4_cnt == 5,
           "%u nodes, root %#x", tb.n4count, tb.root4_ref);
    CHECKF(fabs(c - (2 * TRACE_WIDE4_COST_PACK + 5 * TRACE_WIDE4_COST_TRI)) < 1e-12, "cost %g", c);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Other models (trace_bvh_build_model): bad constants rejected, valid ones
 * give other well-formed trees with the same hits. */
static void t_other_models(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 2000, 21, 0.08) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    trace_bvh_free(&tb);
    char err[256] = "";
    const trace_wide_model bad[] = {{-1, 1, 0, 1}, {1, NAN, 0, 1}, {1, 1, INFINITY, 1},
                                    {1, 1, 0, 0}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        memset(&tb, 0xab, sizeof tb);
        CHECKF(trace_bvh_build_model(&tb, &t, &m, TRACE_LAYOUT_ALL, &bad[i], NULL, err,
                                     sizeof err) == BVH_EINVAL && err[0] && !tb.n2,
               "bad model %zu accepted", i);
        CHECK(trace_bvh_build_model(&tb, &t, &m, TRACE_LAYOUT_ALL, NULL, &bad[i], err,
                                    sizeof err) == BVH_EINVAL && !tb.n2);
    }
    const trace_wide_model ok[] = {{1, 0.1, 0, 4}, {1, 5, 0.5, 1}, {0, 1, 0, 2}};
    for (size_t i = 0; i < sizeof ok / sizeof ok[0]; i++) {
        CHECKF(trace_bvh_build_model(&tb, &t, &m, TRACE_LAYOUT_ALL, &ok[i], &ok[i], err,
                                     sizeof err) == 0, "%s", err);
        CHECKF(check_wide(&tb, 4, err, sizeof err) == 0, "model %zu: %s", i, err);
        CHECKF(check_wide(&tb, 8, err, sizeof err) == 0, "model %zu: %s", i, err);
        cmp_stats cs;
        memset(&cs, 0, sizeof cs);
        CHECKF(check_rand_rays(&m, &tb, 5 + i, 200, &cs) == 0, "model %zu: %s", i, cs.msg);
        trace_bvh_free(&tb);
    }
    bvh_free(&t);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"collapse_gen_sphere", t_gen_sphere},
    {"collapse_gen_soup", t_gen_soup},
    {"collapse_gen_far_offset", t_gen_far_offset},
    {"collapse_gen_duplicates", t_gen_duplicates},
    {"collapse_gen_degenerate", t_gen_degenerate},
    {"collapse_gen_slivers", t_gen_slivers},
    {"collapse_gen_multiscale", t_gen_multiscale},
    {"collapse_random_trees", t_random_trees},
    {"collapse_deep_chains", t_deep_chains},
    {"collapse_scenes", t_scenes},
    {"collapse_cost_api", t_cost_api},
    {"collapse_other_models", t_other_models},
    {NULL, NULL},
};

TEST_MAIN(cases)
