/* test_trace_sliver.c - long slivers lying along a ray's dominant axis:
 * the watertight test's t has too little precision there for the
 * triangle's own box test (trace_common.h, trace_offer), which used to lose
 * such hits (an oa_thor wall 1920 x 1 units, hit by a diffuse bounce ray).
 * Every walk must find what the double-precision brute force finds. */
#include "test_trace_util.h"

#include "build.h"

typedef int (*closest_fn)(const trace_bvh *, const trace_ray *, trace_hit *, trace_counters *);

static const struct {
    const char *name;
    closest_fn fn;
} WALKS[] = {{"binary", trace_closest},
             {"stackless", trace_closest_stackless},
             {"bvh4", trace_closest_bvh4},
             {"bvh8", trace_closest_bvh8},
             {"fast", trace_closest4}};

static int build_all(const mesh_t *m, bvh_t *t, trace_bvh *tb)
{
    bvh_build_opts o;
    bvh_build_opts_default(&o);
    if (bvh_build(m, &o, t, NULL, 0))
        return -1;
    return trace_bvh_build(tb, t, m, NULL, 0);
}

/* Compares every walk with trace_ref_closest on ray r (mesh frame);
 * returns the number of disagreements (hit/miss, or t beyond TRACE_CULL's
 * slack, 1e-3 relative). */
static int compare(const mesh_t *m, const trace_bvh *tb, const trace_ray *r)
{
    double o[3] = {r->o[0], r->o[1], r->o[2]}, d[3] = {r->d[0], r->d[1], r->d[2]};
    trace_ref_hit ref;
    int hr = trace_ref_closest(m, o, d, r->tmax, &ref);
    int bad = 0;
    for (size_t w = 0; w < sizeof WALKS / sizeof WALKS[0]; w++) {
        trace_hit h;
        int got = WALKS[w].fn(tb, r, &h, NULL);
        if (got != hr || (got && fabs((double)h.t - ref.t) > 1e-3 * ref.t)) {
            bad++;
            if (bad == 1 && getenv("SLIVER_VERBOSE"))
                fprintf(stderr, "  %s: got %d tri %u t %.9g, reference %d tri %u t %.9g\n",
                        WALKS[w].name, got, h.tri, (double)h.t, hr, ref.tri, ref.t);
        }
    }
    return bad;
}

/* The oa_thor case itself. */
static void t_oa_thor_wall(void)
{
    double v[9] = {960.5, 504, 127, -959.5, 504, 126, -959.5, 504, 127};
    uint32_t idx[3] = {0, 1, 2};
    mesh_t m;
    char err[256];
    CHECK(mesh_from_doubles(v, 3, idx, 1, &m, err, sizeof err) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(build_all(&m, &t, &tb) == 0);
    trace_ray r = {{(float)(-127.530762 - m.offset[0]), (float)(500.804321 - m.offset[1]),
                    (float)(123.895569 - m.offset[2])},
                   {-0.701940477f, 0.537688136f, 0.467087805f},
                   INFINITY};
    CHECK(compare(&m, &tb, &r) == 0);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Random slivers 1000-2000 long along x, 0.5-1.25 wide (aspect up to
 * 4000), in planes y in [-50, 50], crossed by rays whose dominant axis is x,
 * from origins at least 30 units (1.5-3 % of a sliver's length) from every
 * sliver's plane. Seeded. The earlier culling slack (2^-12) loses 3-8 of
 * these 20000 rays for every seed tried; 2^-10 none. (Closer origins still
 * lose about one hit in ten thousand rays or get t 1 % off: the edge
 * functions themselves cancel there; see trace_tri.h, TRACE_CULL.) */
static void t_random_slivers(void)
{
    enum { N = 300, RAYS = 20000 };
    double *v = malloc(9 * N * sizeof *v);
    uint32_t *idx = malloc(3 * N * sizeof *idx);
    CHECK(v && idx);
    uint64_t seed = 42;
    for (int i = 0; i < N; i++) {
        double len = 1000 + 1000 * test_randf(&seed), wid = 0.5 + 0.75 * test_randf(&seed);
        double x0 = -1000 + 1000 * test_randf(&seed), y = -50 + 100 * test_randf(&seed),
               z = -50 + 100 * test_randf(&seed);
        double p[9] = {x0 + len, y, z + wid, x0, y, z, x0, y, z + wid};
        memcpy(v + 9 * i, p, sizeof p);
        for (int k = 0; k < 3; k++)
            idx[3 * i + k] = (uint32_t)(3 * i + k);
    }
    mesh_t m;
    char err[256];
    CHECK(mesh_from_doubles(v, 3 * N, idx, N, &m, err, sizeof err) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(build_all(&m, &t, &tb) == 0);
    int bad = 0, hits = 0;
    for (int i = 0; i < RAYS; i++) {
        trace_ray r;
        double o[3] = {-1200 + 2400 * test_randf(&seed), 0, -60 + 120 * test_randf(&seed)};
        o[1] = test_randf(&seed) < 0.5 ? -80 - 50 * test_randf(&seed) : 80 + 50 * test_randf(&seed);
        for (int k = 0; k < 3; k++)
            r.o[k] = (float)(o[k] - m.offset[k]);
        r.d[0] = (float)((test_randf(&seed) < 0.5 ? -1 : 1) * (0.6 + 0.4 * test_randf(&seed)));
        r.d[1] = (float)((o[1] < 0 ? 1 : -1) * (0.1 + 0.45 * test_randf(&seed)));
        r.d[2] = (float)(-0.55 + 1.1 * test_randf(&seed));
        r.tmax = INFINITY;
        trace_hit h;
        hits += trace_closest(&tb, &r, &h, NULL);
        bad += compare(&m, &tb, &r) > 0;
    }
    CHECKF(bad == 0, "%d of %d rays disagree with the brute force", bad, RAYS);
    CHECKF(hits > RAYS / 20, "only %d hits: the test does not exercise the slivers", hits);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    free(v);
    free(idx);
}

static const test_case cases[] = {
    {"oa_thor_wall", t_oa_thor_wall},
    {"random_slivers", t_random_slivers},
    {NULL, NULL},
};

TEST_MAIN(cases)
