/* test_trace_sliver.c - long slivers lying along a ray's dominant axis:
 * the watertight test's t has too little precision there for the
 * triangle's own box test (trace_common.h, trace_offer), which used to lose
 * such hits (an oa_thor wall 1920 x 1 units, hit by a diffuse bounce ray).
 * Every walk must find what the double-precision brute force finds. */
#include "test_trace_util.h"

#include "build.h"
#include "gen.h"
#include "trace_tri.h"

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

/* Compares every walk with trace_ref_closest on ray r (mesh frame), and
 * the any-hit walks; returns the number of disagreements (hit/miss, or t
 * more than rel off: TRACE_CULL's slack 1e-3, or the bench's 1e-4). */
static int compare(const mesh_t *m, const trace_bvh *tb, const trace_ray *r, double rel)
{
    double o[3] = {r->o[0], r->o[1], r->o[2]}, d[3] = {r->d[0], r->d[1], r->d[2]};
    trace_ref_hit ref;
    int hr = trace_ref_closest(m, o, d, r->tmax, &ref);
    int bad = 0;
    for (size_t w = 0; w < sizeof WALKS / sizeof WALKS[0]; w++) {
        trace_hit h;
        int got = WALKS[w].fn(tb, r, &h, NULL);
        if (got != hr || (got && fabs((double)h.t - ref.t) > rel * ref.t)) {
            bad++;
            if (getenv("SLIVER_VERBOSE"))
                fprintf(stderr, "  %s: got %d tri %u t %.9g, reference %d tri %u t %.9g\n",
                        WALKS[w].name, got, h.tri, (double)h.t, hr, ref.tri, ref.t);
        }
    }
    bad += trace_occluded(tb, r, NULL, NULL) != hr;
    bad += trace_occluded4(tb, r, NULL, NULL) != hr;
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
    CHECK(compare(&m, &tb, &r, 1e-3) == 0);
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
        bad += compare(&m, &tb, &r, 1e-3) > 0;
    }
    CHECKF(bad == 0, "%d of %d rays disagree with the brute force", bad, RAYS);
    CHECKF(hits > RAYS / 20, "only %d hits: the test does not exercise the slivers", hits);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    free(v);
    free(idx);
}

/* A point of triangle tri at barycentrics (1 - b1 - b2, b1, b2), double. */
static void tri_point(const mesh_t *m, uint32_t tri, double b1, double b2, double p[3])
{
    const uint32_t *ix = m->idx + 3 * (size_t)tri;
    for (int k = 0; k < 3; k++)
        p[k] = (1 - b1 - b2) * m->pos[3 * (size_t)ix[0] + k] + b1 * m->pos[3 * (size_t)ix[1] + k] +
               b2 * m->pos[3 * (size_t)ix[2] + k];
}

/* The generator's diagonal slivers (core/gen_hard.c, like
 * hard_diagonal_slivers.obj), rays as the bench casts them: from eyes
 * outside the cube at points of random slivers, and bounce rays from such
 * points (offset 2^-14 of the scene's size along the normal, as the
 * renderer does) in random directions. The float32 watertight test alone
 * (before its double-precision fallback, trace_tri.h) disagrees with the
 * double reference on 963 of these rays (803 from the eyes): slivers missed
 * or hit through their long edges (108 rays), t off by more than 1e-4
 * where T / det is ill-conditioned, hits behind the origin taken as in
 * front. */
static void t_gen_slivers(void)
{
    enum { N = 3000, RAYS = 12000 };
    gen_mesh g;
    char err[256];
    CHECK(gen_scene("slivers", N, 7, &g, err, sizeof err) == 0);
    mesh_t m;
    CHECK(gen_to_mesh(&g, &m, err, sizeof err) == 0);
    gen_free(&g);
    bvh_t t;
    trace_bvh tb;
    CHECK(build_all(&m, &t, &tb) == 0);
    uint64_t seed = 99;
    int bad = 0, hits = 0;
    for (int i = 0; i < RAYS; i++) {
        uint32_t tri = (uint32_t)(test_rand(&seed) % m.ntris);
        double b1 = test_randf(&seed), b2 = test_randf(&seed), p[3], o[3], d[3];
        if (b1 + b2 > 1)
            b1 = 1 - b1, b2 = 1 - b2;
        tri_point(&m, tri, b1, b2, p);
        if (i % 2 == 0) { /* an eye 150-250 units from the cube's centre */
            double len = 0;
            for (int k = 0; k < 3; k++) {
                d[k] = 2 * test_randf(&seed) - 1;
                len += d[k] * d[k];
            }
            len = sqrt(len);
            double dist = 150 + 100 * test_randf(&seed);
            for (int k = 0; k < 3; k++) {
                o[k] = d[k] / len * dist;
                d[k] = p[k] - o[k];
            }
        } else { /* a bounce ray off the sliver */
            const uint32_t *ix = m.idx + 3 * (size_t)tri;
            const float *v0 = m.pos + 3 * (size_t)ix[0], *v1 = m.pos + 3 * (size_t)ix[1],
                        *v2 = m.pos + 3 * (size_t)ix[2];
            double e1[3], e2[3], n[3], nl = 0, dn = 0;
            for (int k = 0; k < 3; k++) {
                e1[k] = (double)v1[k] - v0[k];
                e2[k] = (double)v2[k] - v0[k];
            }
            n[0] = e1[1] * e2[2] - e1[2] * e2[1];
            n[1] = e1[2] * e2[0] - e1[0] * e2[2];
            n[2] = e1[0] * e2[1] - e1[1] * e2[0];
            for (int k = 0; k < 3; k++)
                nl += n[k] * n[k];
            nl = sqrt(nl);
            double side = test_randf(&seed) < 0.5 ? -1 : 1;
            for (int k = 0; k < 3; k++) {
                n[k] *= side / nl;
                d[k] = 2 * test_randf(&seed) - 1;
                dn += d[k] * n[k];
            }
            for (int k = 0; k < 3; k++) {
                if (dn < 0)
                    d[k] -= 2 * dn * n[k]; /* into n's half space */
                o[k] = p[k] + n[k] * (128.0 / 16384.0);
            }
        }
        trace_ray r = {{(float)o[0], (float)o[1], (float)o[2]},
                       {(float)d[0], (float)d[1], (float)d[2]},
                       INFINITY};
        trace_hit h;
        hits += trace_closest(&tb, &r, &h, NULL);
        bad += compare(&m, &tb, &r, 1e-4) > 0;
    }
    CHECKF(bad == 0, "%d of %d rays disagree with the brute force", bad, RAYS);
    CHECKF(hits > RAYS / 2, "only %d hits: the rays miss the slivers", hits);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* The fallback's bound B (trace_tri.h) of stored triangle r for ray s, and
 * the float edge function of r's edge from vertex 1 to vertex 0 (W). */
static float tri_bound_w(const trace_rs *s, const float *r, float *ew)
{
    float x[3], y[3], A = 0, Z = 0;
    for (int i = 0; i < 3; i++) {
        float z0 = r[4 * s->kz + i] - s->okz;
        x[i] = (r[4 * s->kx + i] - s->okx) - s->sx * z0;
        y[i] = (r[4 * s->ky + i] - s->oky) - s->sy * z0;
        A = fmaxf(A, fmaxf(fabsf(x[i]), fabsf(y[i])));
        Z = fmaxf(Z, fabsf(z0));
    }
    *ew = x[1] * y[0] - y[1] * x[0];
    return trace_tri_bound(A, Z);
}

/* Watertightness where the fallback differs between two triangles sharing
 * an edge: the long edge p0-p1 of a sliver (apex 0.5 off it) and of a large
 * triangle in the same plane whose apex lies 1000 units away on the other
 * side, so that their bounds B (trace_tri.h) differ by two orders of
 * magnitude. Rays aim at points 1e-4 .. 0.05 to either side of the edge:
 * for many, one triangle decides the shared edge in float and the other in
 * double (checked here with the bound's own formula). No ray may pass
 * between them, the one hit must be the reference's triangle, and every
 * walk must return the same hit. */
static void t_shared_edge_mixed(void)
{
    enum { RAYS = 4000 };
    const double p0[3] = {10, 20, 30}, p1[3] = {60, 45, 70}, mid[3] = {35, 32.5, 50};
    const double side[3] = {0, 0.5, 0.01}; /* the sliver's apex from mid */
    double v[12];
    for (int k = 0; k < 3; k++) {
        v[k] = p0[k];
        v[3 + k] = p1[k];
        v[6 + k] = mid[k] + side[k];
        v[9 + k] = mid[k] - side[k] * 2000;
    }
    uint32_t idx[6] = {0, 1, 2, 1, 0, 3};
    mesh_t m;
    char err[256];
    CHECK(mesh_from_doubles(v, 4, idx, 2, &m, err, sizeof err) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(build_all(&m, &t, &tb) == 0);
    float rec[2][TRACE_TRI_FLOATS];
    for (int tri = 0; tri < 2; tri++)
        for (int a = 0; a < 3; a++) {
            for (int j = 0; j < 3; j++)
                rec[tri][4 * a + j] = m.pos[3 * (size_t)m.idx[3 * tri + j] + a];
            rec[tri][4 * a + 3] = 0;
        }
    double sl = sqrt(side[0] * side[0] + side[1] * side[1] + side[2] * side[2]);
    uint64_t seed = 5;
    int misses = 0, mixed = 0, differ = 0, wrong = 0;
    for (int i = 0; i < RAYS; i++) {
        double p[3], o[3], d[3], f = 0.2 + 0.6 * test_randf(&seed);
        double off = pow(10, -4 + 2.7 * test_randf(&seed)) * (test_rand(&seed) & 1 ? 1 : -1);
        for (int k = 0; k < 3; k++)
            p[k] = p0[k] + f * (p1[k] - p0[k]) + off * side[k] / sl - m.offset[k];
        for (int k = 0; k < 3; k++) {
            o[k] = p[k] + (k == 0 ? -200 : 40) + 20 * test_randf(&seed);
            d[k] = p[k] - o[k];
        }
        trace_ray r = {{(float)o[0], (float)o[1], (float)o[2]},
                       {(float)d[0], (float)d[1], (float)d[2]},
                       INFINITY};
        trace_rs s;
        CHECK(trace_rs_init(&s, &r));
        float w0, w1;
        float b0 = tri_bound_w(&s, rec[0], &w0), b1 = tri_bound_w(&s, rec[1], &w1);
        /* the same edge: W of the sliver (v1 -> v0), W of the other (v0 -> v1) */
        CHECK(w0 == -w1);
        mixed += (fabsf(w0) <= b0) != (fabsf(w1) <= b1);
        trace_hit h0, h;
        int got = trace_closest(&tb, &r, &h0, NULL);
        misses += !got;
        double od[3] = {r.o[0], r.o[1], r.o[2]}, dd[3] = {r.d[0], r.d[1], r.d[2]};
        trace_ref_hit ref;
        wrong += got && (!trace_ref_closest(&m, od, dd, INFINITY, &ref) || ref.tri != h0.tri);
        for (size_t w = 1; w < sizeof WALKS / sizeof WALKS[0]; w++) {
            int gw = WALKS[w].fn(&tb, &r, &h, NULL);
            differ += gw != got || (got && (h.tri != h0.tri || h.t != h0.t));
        }
    }
    CHECKF(misses == 0, "%d of %d rays next to the shared edge hit neither triangle", misses,
           RAYS);
    CHECKF(wrong == 0, "%d rays hit the other triangle than the reference", wrong);
    CHECKF(differ == 0, "%d walk answers differ from the binary walk's", differ);
    if (getenv("SLIVER_VERBOSE"))
        fprintf(stderr, "  mixed %d of %d\n", mixed, RAYS);
    CHECKF(mixed > RAYS / 10, "only %d rays decide the edge in float in one triangle and in "
                              "double in the other", mixed);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"oa_thor_wall", t_oa_thor_wall},
    {"random_slivers", t_random_slivers},
    {"gen_slivers", t_gen_slivers},
    {"shared_edge_mixed", t_shared_edge_mixed},
    {NULL, NULL},
};

TEST_MAIN(cases)
