/* test_trace_portable.c - the portable (non-SIMD) fallbacks of the 4-wide
 * and the binary tracers: core/trace_wide.c and core/trace.c compiled a
 * second time here with TRACE_PORTABLE and their public names renamed, and
 * compared with the library's tracers (4-wide SIMD, 8-wide when the CPU has
 * AVX2, binary SSE), which must agree bit for bit, work counters included. */
#define TRACE_PORTABLE 1
#define trace_wide4_kind trace_wide4_kind_portable
#define trace_closest_bvh4 trace_closest4_portable
#define trace_occluded_bvh4 trace_occluded4_portable
#include "trace_wide.c"
#undef trace_wide4_kind
#undef trace_closest_bvh4
#undef trace_occluded_bvh4
#define trace_closest trace_closest2_portable
#define trace_occluded trace_occluded2_portable
#define trace_closest_stackless trace_closest_stackless_portable
#define trace_occluded_stackless trace_occluded_stackless_portable
#define trace_world_rays trace_world_rays_portable
#include "trace.c"
#undef trace_closest
#undef trace_occluded
#undef trace_closest_stackless
#undef trace_occluded_stackless
#undef trace_world_rays

#include <string.h>

/* the library's (SIMD) versions, whose declarations the renaming hid */
int trace_closest_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
int trace_occluded_bvh4(const trace_bvh *tb, const trace_ray *r, trace_hit *h, trace_counters *c);
const char *trace_wide4_kind(void);

#include "test_trace_util.h"

static int compare(const mesh_t *m, uint32_t max_leaf, uint64_t seed, uint32_t nrays)
{
    bvh_t t;
    trace_bvh tb;
    if (mk_tree(m, BVH_BUILD_SAH_BINNED, max_leaf, &t, &tb))
        return -1;
    uint64_t s = seed;
    int bad = 0;
    double sc = mesh_scale(m);
    for (uint32_t i = 0; i < nrays && !bad; i++) {
        trace_ray r;
        rand_ray(m, &s, sc, &r);
        trace_hit a, b, c, d;
        trace_counters ca = {0}, cb = {0}, oa = {0}, ob = {0};
        int ha = trace_closest4_portable(&tb, &r, &a, &ca);
        int hb = trace_closest_bvh4(&tb, &r, &b, &cb);
        int hc = trace_closest(&tb, &r, &c, NULL);
        int hd = trace_closest4(&tb, &r, &d, NULL); /* the fast path (8-wide with AVX2) */
        bad = ha != hb || ha != hc || ha != hd || !same_hit(&a, &b) || !same_hit(&a, &c) ||
              !same_hit(&a, &d) || ca.nodes != cb.nodes || ca.tris != cb.tris;
        bad = bad || trace_occluded4_portable(&tb, &r, NULL, &oa) != ha ||
              trace_occluded_bvh4(&tb, &r, NULL, &ob) != ha || oa.nodes != ob.nodes ||
              oa.tris != ob.tris;
        /* the binary path: its portable build against the SSE one */
        trace_counters pa = {0}, pb = {0}, qa = {0}, qb = {0};
        trace_hit e;
        int he = trace_closest2_portable(&tb, &r, &e, &pa);
        bad = bad || he != ha || !same_hit(&e, &c) || trace_closest(&tb, &r, &c, &pb) != ha ||
              pa.nodes != pb.nodes || pa.tris != pb.tris;
        bad = bad || trace_occluded2_portable(&tb, &r, NULL, &qa) != ha ||
              trace_occluded(&tb, &r, NULL, &qb) != ha || qa.nodes != qb.nodes ||
              qa.tris != qb.tris;
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    return bad ? -1 : 0;
}

static void t_portable_equals_simd(void)
{
    CHECK(strcmp(trace_wide4_kind_portable(), "bvh4-portable") == 0);
    CHECK(trace_wide4_kind() != NULL && trace_wide_kind() != NULL);
    mesh_t m;
    CHECK(mk_soup(&m, 1200, 17, 0.3) == 0);
    CHECK(compare(&m, 1, 1, 3000) == 0);
    CHECK(compare(&m, 6, 2, 1000) == 0);
    mesh_free(&m);
    const double c[3] = {0, 0, 0};
    CHECK(mk_cube(&m, 6, c, 1.0) == 0);
    CHECK(compare(&m, 1, 3, 3000) == 0); /* axis-aligned faces: NaN slabs */
    mesh_free(&m);
}

static void t_portable_edge_rays(void)
{
    mesh_t m;
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_cube_tree(&m, &t, &tb) == 0);
    trace_ray rs[] = {{{-5, 1, 0.2f}, {1, 0, 0}, INFINITY},
                      {{-5, 0.5f, 0.5f}, {1, 0, 0}, INFINITY},
                      {{0.3f, 5, 0.2f}, {-0.0f, -1, 0}, INFINITY},
                      {{NAN, 0, 0}, {1, 0, 0}, INFINITY},
                      {{-5, 0, 0}, {0, 0, 0}, INFINITY}};
    for (size_t i = 0; i < sizeof rs / sizeof *rs; i++) {
        trace_hit a, b;
        int ha = trace_closest4_portable(&tb, &rs[i], &a, NULL), hb = trace_closest(&tb, &rs[i], &b, NULL);
        CHECKF(ha == hb && same_hit(&a, &b), "ray %zu", i);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"portable_equals_simd", t_portable_equals_simd},
    {"portable_edge_rays", t_portable_edge_rays},
    {NULL, NULL},
};

TEST_MAIN(cases)
