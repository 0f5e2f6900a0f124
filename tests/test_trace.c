/* test_trace.c - the ray caster (trace.h): every tracer against the
 * double-precision brute-force reference on random and camera rays, exact
 * agreement between the binary, stackless and 4-wide tracers, any-hit
 * versus closest hit, watertightness on closed meshes, edge-case rays,
 * degenerate triangles, deep trees, malformed trees and world-frame rays. */
#include "test_trace_util.h"

#include "camera.h"

#include <string.h>

static const double ORIGIN[3] = {0, 0, 0};

/* Random rays through a mesh with every builder; returns via CHECKF. */
static void run_random_n(const mesh_t *m, uint32_t nrays, uint64_t seed, uint32_t max_leaf,
                         int nbuilders, cmp_stats *cs)
{
    static const bvh_builder bs[2] = {BVH_BUILD_SAH_BINNED, BVH_BUILD_MEDIAN};
    double sc = mesh_scale(m);
    for (int bi = 0; bi < nbuilders; bi++) {
        bvh_t t;
        trace_bvh tb;
        CHECK(mk_tree(m, bs[bi], max_leaf, &t, &tb) == 0);
        uint64_t s = seed;
        for (uint32_t i = 0; i < nrays; i++) {
            trace_ray r;
            rand_ray(m, &s, sc, &r);
            if (check_ray(m, &tb, &r, sc, cs)) {
                trace_bvh_free(&tb);
                bvh_free(&t);
                CHECKF(0, "builder %d ray %u: %s", bi, i, cs->msg);
            }
        }
        trace_bvh_free(&tb);
        bvh_free(&t);
    }
}

static void run_random(const mesh_t *m, uint32_t nrays, uint64_t seed, uint32_t max_leaf,
                       cmp_stats *cs)
{
    run_random_n(m, nrays, seed, max_leaf, 2, cs);
}

static void t_random_sphere(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 48, 24, ORIGIN, 1.0) == 0);
    cmp_stats cs = {0};
    run_random(&m, 1500, 1, 1, &cs);
    mesh_free(&m);
    if (test_failed())
        return;
    CHECKF(cs.hits > cs.rays / 4, "only %llu hits of %llu rays", (unsigned long long)cs.hits,
           (unsigned long long)cs.rays);
}

static void t_random_cube(void)
{
    mesh_t m;
    const double c[3] = {3, -2, 5};
    CHECK(mk_cube(&m, 8, c, 2.0) == 0);
    cmp_stats cs = {0};
    run_random(&m, 1500, 2, 4, &cs);
    mesh_free(&m);
}

static void t_random_soup(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 1500, 7, 0.3) == 0);
    cmp_stats cs = {0};
    run_random(&m, 1500, 3, 1, &cs);
    if (!test_failed())
        run_random(&m, 500, 4, 8, &cs); /* multi-triangle leaves */
    mesh_free(&m);
}

static void t_random_grid(void)
{
    mesh_t m;
    CHECK(mk_grid(&m, 30) == 0);
    cmp_stats cs = {0};
    run_random(&m, 1500, 5, 1, &cs);
    mesh_free(&m);
}

/* The scene corpus when present: a sample of random rays each. */
static void t_random_scenes(void)
{
    static const char *names[] = {"bunny.obj", "hard_far_offset.obj", "hard_duplicate_10k.obj",
                                  "hard_degenerate_mix.obj", "hard_coplanar_z0.obj",
                                  "hard_diagonal_slivers.obj", "hard_multiscale.obj"};
    int found = 0;
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        const char *path = test_scene(names[i]);
        if (!path)
            continue;
        found++;
        mesh_t m;
        char err[256];
        CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s: %s",
               names[i], err);
        cmp_stats cs = {0};
        run_random_n(&m, m.ntris > 20000 ? 60 : 200, 11 + i, 1, 1, &cs);
        mesh_free(&m);
        if (test_failed())
            return;
    }
    if (!found)
        SKIP("no scenes");
}

/* Camera rays through every pixel of a small image. */
static void t_camera_rays(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 32, 16, ORIGIN, 1.0) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    double eye[3], target[3], up[3];
    camera_default_view(&m, 45, 48, 32, eye, target, up);
    camera cam;
    char err[256];
    CHECKF(camera_init(&cam, eye, target, up, 45, 48, 32, m.offset, err, sizeof err) == 0, "%s", err);
    cmp_stats cs = {0};
    int fail = 0;
    for (uint32_t y = 0; y < 32 && !fail; y++)
        for (uint32_t x = 0; x < 48 && !fail; x++) {
            trace_ray r;
            camera_ray(&cam, x, y, &r);
            fail = check_ray(&m, &tb, &r, 1.0, &cs);
        }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
    /* the default view frames the sphere: the centre pixel hits, corners miss */
    CHECKF(cs.hits > 48 * 32 / 8 && cs.hits < 48 * 32 / 2, "%llu hits", (unsigned long long)cs.hits);
}

/* Unit normal of triangle tri (double, from the stored floats). */
static void tri_normal(const mesh_t *m, uint32_t tri, double n[3])
{
    const float *v[3] = {tri_vert(m, tri, 0), tri_vert(m, tri, 1), tri_vert(m, tri, 2)};
    double e1[3], e2[3];
    for (int k = 0; k < 3; k++) {
        e1[k] = (double)v[1][k] - v[0][k];
        e2[k] = (double)v[2][k] - v[0][k];
    }
    n[0] = e1[1] * e2[2] - e1[2] * e2[1];
    n[1] = e1[2] * e2[0] - e1[0] * e2[2];
    n[2] = e1[0] * e2[1] - e1[1] * e2[0];
    double l = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (int k = 0; k < 3; k++)
        n[k] /= l;
}

/* 1 if every triangle around vertex a (and b, when b != UINT32_MAX: the
 * triangles sharing edge a-b) faces direction dir with cosine >= 0.3, so a
 * ray arriving along -dir enters the closed mesh there (not a silhouette). */
static int front_facing(const mesh_t *m, const uint32_t *first, const uint32_t *list, uint32_t a,
                        uint32_t b, const double dir[3])
{
    for (uint32_t i = first[a]; i < first[a + 1]; i++) {
        uint32_t tri = list[i];
        const uint32_t *ix = m->idx + 3 * (size_t)tri;
        if (b != UINT32_MAX && ix[0] != b && ix[1] != b && ix[2] != b)
            continue;
        double n[3];
        tri_normal(m, tri, n);
        if (n[0] * dir[0] + n[1] * dir[1] + n[2] * dir[2] < 0.3)
            return 0;
    }
    return 1;
}

/* Rays from an interior point (the frame's centre) and from outside at every
 * vertex and at a point on every edge of a closed convex mesh; counts the rays
 * that get through. Outside origins are chosen in front of all the faces
 * around the target (a silhouette point may legitimately be grazed). */
static uint32_t watertight_misses(const mesh_t *m, uint64_t seed, uint32_t *tested)
{
    bvh_t t;
    trace_bvh tb;
    if (mk_tree(m, BVH_BUILD_SAH_BINNED, 1, &t, &tb))
        return UINT32_MAX;
    /* vertex -> triangles */
    uint32_t *first = calloc(m->nverts + 1, sizeof *first), *list = malloc(3 * sizeof *list * m->ntris);
    uint32_t *fill = calloc(m->nverts, sizeof *fill);
    for (uint32_t i = 0; i < 3 * m->ntris; i++)
        first[m->idx[i] + 1]++;
    for (uint32_t v = 0; v < m->nverts; v++)
        first[v + 1] += first[v];
    for (uint32_t i = 0; i < 3 * m->ntris; i++)
        list[first[m->idx[i]] + fill[m->idx[i]]++] = i / 3;
    uint32_t miss = 0, n = 0;
    uint64_t s = seed;
    double sc = mesh_scale(m);
    for (uint32_t tri = 0; tri < m->ntris; tri++) {
        const uint32_t *ix = m->idx + 3 * (size_t)tri;
        double nrm[3];
        tri_normal(m, tri, nrm);
        for (int j = 0; j < 3; j++) {
            for (int kind = 0; kind < 2; kind++) {
                const float *va = tri_vert(m, tri, j), *vb = tri_vert(m, tri, (j + 1) % 3);
                float p[3];
                double f = test_randf(&s);
                for (int k = 0; k < 3; k++)
                    p[k] = kind == 0 ? va[k] : (float)(va[k] + f * ((double)vb[k] - va[k]));
                trace_ray r;
                for (int k = 0; k < 3; k++) {
                    r.o[k] = 0.0f;
                    r.d[k] = p[k];
                }
                r.tmax = INFINITY;
                trace_hit h;
                n += 3;
                miss += !trace_closest(&tb, &r, &h, NULL) || h.t > 1.0f + 1e-5f;
                miss += !trace_closest4(&tb, &r, &h, NULL) || h.t > 1.0f + 1e-5f;
                miss += !trace_occluded(&tb, &r, NULL, NULL);
                double dir[3];
                int ok = 0;
                for (int tries = 0; tries < 8 && !ok; tries++) {
                    rand_dir(&s, dir);
                    double dot = dir[0] * nrm[0] + dir[1] * nrm[1] + dir[2] * nrm[2];
                    if (dot < 0)
                        for (int k = 0; k < 3; k++)
                            dir[k] = -dir[k];
                    ok = front_facing(m, first, list, ix[j], kind ? ix[(j + 1) % 3] : UINT32_MAX, dir);
                }
                if (!ok)
                    continue;
                for (int k = 0; k < 3; k++) {
                    r.o[k] = (float)(p[k] + 3 * sc * dir[k]);
                    r.d[k] = p[k] - r.o[k];
                }
                n += 3;
                miss += !trace_closest(&tb, &r, &h, NULL) || h.t > 1.0f + 1e-5f;
                miss += !trace_closest4(&tb, &r, &h, NULL) || h.t > 1.0f + 1e-5f;
                miss += !trace_occluded4(&tb, &r, NULL, NULL);
            }
        }
    }
    free(first);
    free(list);
    free(fill);
    trace_bvh_free(&tb);
    bvh_free(&t);
    *tested = n;
    return miss;
}

static void t_watertight_sphere(void)
{
    mesh_t m;
    CHECK(mk_sphere(&m, 64, 32, ORIGIN, 1.0) == 0);
    uint32_t n, miss = watertight_misses(&m, 21, &n);
    mesh_free(&m);
    CHECKF(miss == 0, "%u of %u rays got through", miss, n);
    const double far[3] = {1e7, -1e7, 1e7}; /* the mesh frame keeps this exact */
    CHECK(mk_sphere(&m, 40, 20, far, 0.5) == 0);
    miss = watertight_misses(&m, 22, &n);
    mesh_free(&m);
    CHECKF(miss == 0, "far sphere: %u of %u rays got through", miss, n);
}

static void t_watertight_cube(void)
{
    mesh_t m;
    const double c[3] = {0.25, -0.5, 0.125};
    CHECK(mk_cube(&m, 12, c, 1.5) == 0);
    uint32_t n, miss = watertight_misses(&m, 23, &n);
    mesh_free(&m);
    CHECKF(miss == 0, "%u of %u rays got through", miss, n);
}

/* Any-hit equals (closest != miss) for random tmax. */
static void t_anyhit(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 800, 9, 0.4) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 2, &t, &tb) == 0);
    uint64_t s = 99;
    int bad = 0;
    for (int i = 0; i < 4000 && !bad; i++) {
        trace_ray r;
        rand_ray(&m, &s, 1.0, &r);
        r.tmax = (float)(3 * test_randf(&s));
        trace_hit h;
        int c = trace_closest(&tb, &r, &h, NULL);
        bad = trace_occluded(&tb, &r, NULL, NULL) != c || trace_occluded4(&tb, &r, NULL, NULL) != c ||
              trace_occluded_stackless(&tb, &r, NULL, NULL) != c || (c && h.t > r.tmax);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECK(!bad);
}

/* Counters: the wide path visits fewer nodes, both test the same kind of work. */
static void t_counters(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 2000, 13, 0.2) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    trace_counters c2 = {0}, c4 = {0}, cs = {0};
    uint64_t s = 5;
    for (int i = 0; i < 500; i++) {
        trace_ray r;
        rand_ray(&m, &s, 1.0, &r);
        trace_closest(&tb, &r, &(trace_hit){0}, &c2);
        trace_closest4(&tb, &r, &(trace_hit){0}, &c4);
        trace_closest_stackless(&tb, &r, &(trace_hit){0}, &cs);
    }
    CHECK(c2.rays == 500 && c4.rays == 500 && cs.rays == 500);
    CHECKF(c4.nodes < c2.nodes && c2.nodes > 0 && c2.tris > 0 && cs.nodes > 0,
           "binary %llu wide %llu nodes", (unsigned long long)c2.nodes, (unsigned long long)c4.nodes);
    CHECK(trace_bvh_bytes(&tb) > 0 && tb.ntris == m.ntris && tb.depth4 <= tb.depth2);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* The 8-wide AVX2 path (skipped on CPUs without AVX2): built, chosen by the
 * fast path, fewer nodes than the 4-wide one, and the same hits as every
 * other tracer - on one-triangle leaves and on big leaves that take several
 * packs of eight (median builder, up to 20 triangles per leaf). */
static void t_avx2_path(void)
{
    if (!trace_cpu_avx2())
        SKIP("the CPU has no AVX2 (or this build has no AVX2 path)");
    CHECK(strcmp(trace_wide_kind(), "bvh8-avx2") == 0);
    mesh_t m;
    CHECK(mk_soup(&m, 3000, 23, 0.25) == 0);
    static const struct {
        bvh_builder b;
        uint32_t max_leaf;
    } cfg[3] = {{BVH_BUILD_SAH_BINNED, 1}, {BVH_BUILD_SAH_BINNED, 4}, {BVH_BUILD_MEDIAN, 20}};
    for (int ci = 0; ci < 3; ci++) {
        bvh_t t;
        trace_bvh tb;
        CHECK(mk_tree(&m, cfg[ci].b, cfg[ci].max_leaf, &t, &tb) == 0);
        CHECK(tb.n8 != NULL && tb.p8 != NULL && tb.depth8 >= 1 && tb.depth8 <= tb.depth4);
        trace_counters c4 = {0}, c8 = {0}, o4 = {0}, o8 = {0};
        cmp_stats cs = {0};
        uint64_t s = 40 + (uint64_t)ci;
        int fail = 0;
        for (int i = 0; i < 1500 && !fail; i++) {
            trace_ray r;
            rand_ray(&m, &s, 1.0, &r);
            trace_hit h;
            trace_closest_bvh4(&tb, &r, &h, &c4);
            trace_closest_bvh8(&tb, &r, &h, &c8);
            trace_occluded_bvh4(&tb, &r, NULL, &o4);
            trace_occluded_bvh8(&tb, &r, NULL, &o8);
            fail = check_ray(&m, &tb, &r, 1.0, &cs);
        }
        trace_bvh_free(&tb);
        bvh_free(&t);
        if (fail)
            mesh_free(&m);
        CHECKF(!fail, "config %d: %s", ci, cs.msg);
        CHECKF(c8.nodes < c4.nodes && o8.nodes <= o4.nodes && c8.rays == 1500,
               "config %d: 8-wide %llu nodes, 4-wide %llu", ci, (unsigned long long)c8.nodes,
               (unsigned long long)c4.nodes);
    }
    mesh_free(&m);
}

/* The 8-wide walks are compiled once per dominant axis of the ray and leave
 * the watertight test's kx, ky unswapped when d[kz] < 0 (trace_wide8.c);
 * their set-up fills the ray state on SSE lanes. Rays of every dominant axis
 * and sign on the cube [-1, 1]^3 (vertices on multiples of 0.5), many of
 * them along the grid lines (edge functions exactly 0: the double-precision
 * retest), give every walk's hits bit for bit and the reference's. */
static void t_axes_and_signs(void)
{
    mesh_t m;
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_cube_tree(&m, &t, &tb) == 0);
    static const float lat[3] = {0.0f, 0.125f, -0.25f};
    cmp_stats cs = {0};
    int fail = 0, hits = 0;
    for (int kz = 0; kz < 3 && !fail; kz++)
        for (int sg = -1; sg <= 1 && !fail; sg += 2)
            for (int i = 0; i < 81 * 9 && !fail; i++) {
                const int ka = (kz + 1) % 3, kb = (kz + 2) % 3;
                trace_ray r;
                r.o[kz] = -5.0f * (float)sg;
                r.o[ka] = -1.0f + 0.25f * (float)(i % 9);
                r.o[kb] = -1.0f + 0.25f * (float)(i / 9 % 9);
                r.d[kz] = (float)sg;
                r.d[ka] = lat[i / 81 % 3];
                r.d[kb] = lat[i / 243 % 3];
                r.tmax = INFINITY;
                fail = check_ray(&m, &tb, &r, 1.0, &cs);
                trace_hit h;
                hits += trace_closest4(&tb, &r, &h, NULL);
            }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
    CHECKF(hits > 6 * 81 * 9 / 2, "%d hits", hits);
}

/* Edge-case rays on a cube [-1, 1]^3 (4 x 4 quads per face). */
static void t_edge_rays(void)
{
    mesh_t m;
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_cube_tree(&m, &t, &tb) == 0);
    cmp_stats cs = {0};
    trace_hit h;
    /* axis-parallel: two zero direction components */
    trace_ray r = {{-5, 0.3f, 0.2f}, {1, 0, 0}, INFINITY};
    CHECK(check_ray(&m, &tb, &r, 1, &cs) == 0);
    CHECK(trace_closest(&tb, &r, &h, NULL) && h.t == 4.0f);
    r.d[0] = 0.5f; /* t in units of d */
    CHECK(trace_closest4(&tb, &r, &h, NULL) && h.t == 8.0f);
    r.d[0] = -0.0f, r.d[1] = -1.0f, r.o[0] = 0.3f, r.o[1] = 5.0f; /* negative, with -0 */
    CHECK(check_ray(&m, &tb, &r, 1, &cs) == 0);
    CHECK(trace_closest(&tb, &r, &h, NULL) && h.t == 4.0f);
    /* origin on the boxes' slab planes, ray parallel to them (0 * inf = NaN) */
    trace_ray rp[4] = {{{-5, 1, 0.2f}, {1, 0, 0}, INFINITY},
                       {{-5, 1, 1}, {1, 0, 0}, INFINITY},
                       {{-5, 0.5f, 0.5f}, {1, 0, 0}, INFINITY},
                       {{0.5f, -5, 0}, {0, 1, 0}, INFINITY}};
    for (int i = 0; i < 4; i++) {
        trace_hit a, b, c;
        int ha = trace_closest(&tb, &rp[i], &a, NULL), hb = trace_closest4(&tb, &rp[i], &b, NULL);
        int hc = trace_closest_stackless(&tb, &rp[i], &c, NULL);
        CHECKF(ha == hb && ha == hc && same_hit(&a, &b) && same_hit(&a, &c), "plane ray %d", i);
        CHECKF(ha && a.t == 4.0f, "plane ray %d: hit %d t %g", i, ha, a.t);
        CHECK(trace_occluded(&tb, &rp[i], NULL, NULL) == ha);
    }
    /* tmax = 0: off the surface misses; on a vertex of the surface may hit at 0 */
    trace_ray z = {{-5, 0.3f, 0.2f}, {1, 0, 0}, 0.0f};
    CHECK(!trace_closest(&tb, &z, &h, NULL) && h.tri == UINT32_MAX && isinf(h.t));
    CHECK(!trace_occluded4(&tb, &z, NULL, NULL));
    trace_ray zs = {{-1, -1, -1}, {1, 0.5f, 0.25f}, 0.0f};
    int hz = trace_closest(&tb, &zs, &h, NULL);
    CHECK(!hz || h.t == 0.0f);
    CHECK(trace_closest4(&tb, &zs, &h, NULL) == hz && trace_occluded(&tb, &zs, NULL, NULL) == hz);
    /* starting on a surface: inside a face, going in and going out */
    trace_ray on[2] = {{{-1, 0.3f, 0.2f}, {1, 0.1f, 0}, INFINITY},
                       {{-1, 0.3f, 0.2f}, {-1, 0.1f, 0}, INFINITY}};
    for (int i = 0; i < 2; i++) {
        trace_hit a, b;
        int ha = trace_closest(&tb, &on[i], &a, NULL), hb = trace_closest4(&tb, &on[i], &b, NULL);
        CHECK(ha == hb && same_hit(&a, &b));
        CHECK(ha ? a.t >= 0.0f : 1);
        CHECK(trace_occluded(&tb, &on[i], NULL, NULL) == ha);
    }
    CHECK(trace_closest(&tb, &on[0], &h, NULL) && (h.t == 0.0f || fabsf(h.t - 2.0f) < 1e-5f));
    /* NaN and Inf anywhere, zero direction, negative tmax: misses */
    const float nan = NAN;
    trace_ray bad[] = {{{nan, 0, 0}, {1, 0, 0}, INFINITY}, {{-5, 0, 0}, {nan, 0, 0}, INFINITY},
                       {{-5, 0, 0}, {1, 0, nan}, INFINITY}, {{-5, 0, 0}, {1, 0, 0}, nan},
                       {{-5, 0, 0}, {INFINITY, 0, 0}, INFINITY}, {{-INFINITY, 0, 0}, {1, 0, 0}, INFINITY},
                       {{-5, 0, 0}, {0, 0, 0}, INFINITY}, {{-5, 0, 0}, {-0.0f, 0, 0}, INFINITY},
                       {{-5, 0, 0}, {1, 0, 0}, -1.0f}};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        CHECKF(!trace_closest(&tb, &bad[i], &h, NULL) && h.tri == UINT32_MAX && isinf(h.t),
               "bad ray %zu", i);
        CHECKF(!trace_closest4(&tb, &bad[i], &h, NULL) && !trace_occluded(&tb, &bad[i], NULL, NULL) &&
                   !trace_occluded4(&tb, &bad[i], NULL, NULL) &&
                   !trace_closest_stackless(&tb, &bad[i], NULL, NULL),
               "bad ray %zu", i);
    }
    /* direction magnitudes far from 1: t scales exactly */
    trace_ray base = {{-5, 0.3f, 0.2f}, {0.75f, 0.0625f, -0.03125f}, INFINITY};
    trace_hit hb0;
    CHECK(trace_closest(&tb, &base, &hb0, NULL));
    for (int e = -120; e <= 120; e += 40) {
        trace_ray sr = base;
        for (int k = 0; k < 3; k++)
            sr.d[k] = ldexpf(base.d[k], e);
        trace_hit a, b;
        CHECKF(trace_closest(&tb, &sr, &a, NULL) && trace_closest4(&tb, &sr, &b, NULL), "scale %d", e);
        CHECKF(a.tri == hb0.tri && a.t == ldexpf(hb0.t, -e) && same_hit(&a, &b), "scale 2^%d: t %g",
               e, a.t);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Degenerate triangles (repeated vertices, collinear, zero-size) are never hit,
 * even when they lie across the ray in front of a real one. */
static void t_degenerate(void)
{
    const double v[] = {-1, -1, 0, 1, -1, 0, 0, 1, 0,        /* 0-2 real triangle in z = 0 */
                        -1, 0, 1, 1, 0, 1, 0, 0, 1,          /* 3-5 collinear, z = 1 */
                        0.1, 0.1, 2, 0.1, 0.1, 2, 0.1, 0.1, 2, /* 6-8 a point */
                        -1, -1, 3, 1, 1, 3, 0, 0, 3};       /* 9-11 collinear diagonal */
    const uint32_t idx[] = {3, 4, 5, 6, 7, 8, 9, 10, 11, 0, 1, 2, 0, 0, 1, 9, 11, 10};
    mesh_t m;
    char err[256];
    CHECKF(mesh_from_doubles(v, 12, idx, 6, &m, err, sizeof err) == 0, "%s", err);
    CHECK(m.degenerate == 5);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    CHECK(tb.ntris == 1 && tb.degenerate == 5);
    cmp_stats cs = {0};
    for (int i = 0; i < 9; i++) {
        float x = -0.4f + 0.1f * i;
        trace_ray r = {{x, -0.5f, 5.0f - (float)m.offset[2]}, {0, 0, -1}, INFINITY};
        trace_hit h;
        CHECKF(check_ray(&m, &tb, &r, 2, &cs) == 0, "%s", cs.msg);
        CHECK(trace_closest(&tb, &r, &h, NULL) && h.tri == 3);
    }
    /* a ray along the collinear triangle's line */
    trace_ray r = {{-2, 0, (float)(1 - m.offset[2])}, {1, 0, 0}, INFINITY};
    CHECK(!trace_closest(&tb, &r, NULL, NULL) && !trace_occluded4(&tb, &r, NULL, NULL));
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* A caterpillar tree over nt triangles: each inner node has a leaf (one
 * triangle) and the rest; depth nt. */
static int caterpillar(const mesh_t *m, bvh_t *t)
{
    uint32_t nt = m->ntris;
    if (bvh_init(t, 2 * nt - 1, nt, NULL, 0))
        return -1;
    for (uint32_t i = 0; i < nt; i++)
        t->tris[i] = i;
    /* node 2i: inner (or the last leaf), node 2i+1: leaf of triangle i */
    for (uint32_t i = 0; i + 1 < nt; i++) {
        bvh_node *in = &t->nodes[2 * i], *lf = &t->nodes[2 * i + 1];
        in->parent = i ? 2 * (i - 1) : BVH_NONE;
        in->left = 2 * i + 1;
        in->right = 2 * i + 2;
        in->count = 0;
        lf->parent = 2 * i;
        lf->left = i;
        lf->right = BVH_NONE;
        lf->count = 1;
    }
    bvh_node *last = &t->nodes[2 * nt - 2];
    last->parent = nt > 1 ? 2 * (nt - 2) : BVH_NONE;
    last->left = nt - 1;
    last->right = BVH_NONE;
    last->count = 1;
    t->nnodes = 2 * nt - 1;
    t->root = 0;
    bvh_refit_all(t, m);
    return 0;
}

static void deep_case(uint32_t ndup, uint32_t nother, int expect_stackless)
{
    /* ndup copies of one triangle (distinct vertex ids), then nother others */
    uint32_t nt = ndup + nother;
    double *v = malloc(9 * sizeof *v * nt);
    uint32_t *idx = malloc(3 * sizeof *idx * nt);
    uint64_t s = 31;
    for (uint32_t i = 0; i < nt; i++) {
        double base[9] = {-1, -1, 0, 1, -1, 0, 0, 1, 0.5};
        for (int j = 0; j < 9; j++)
            v[9 * i + j] = i < ndup ? base[j] : base[j] * 0.3 + (test_randf(&s) - 0.5) * 3;
        for (int j = 0; j < 3; j++)
            idx[3 * i + j] = 3 * i + (uint32_t)j;
    }
    mesh_t m;
    char err[256];
    int rc = mesh_from_doubles(v, 3 * nt, idx, nt, &m, err, sizeof err);
    free(v);
    free(idx);
    CHECKF(rc == 0, "%s", err);
    bvh_t t;
    CHECK(caterpillar(&m, &t) == 0);
    CHECKF(bvh_validate(&t, &m, err, sizeof err) == 0, "%s", err);
    trace_bvh tb;
    CHECKF(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0, "%s", err);
    CHECKF((tb.depth2 > TRACE_STACK) == expect_stackless, "depth %u", tb.depth2);
    CHECK(tb.depth4 >= 1 && tb.depth4 <= tb.depth2);
    /* however deep, a caterpillar never pushes on the binary stack nor on the
     * 8-wide closest-hit one (one inner child per node): those walks keep
     * their fixed stacks */
    CHECKF(tb.stack2 == 0, "stack bound %u", tb.stack2);
    CHECK(!strcmp(trace_walk_kind(&tb, 0, 0), "bvh2"));
    CHECKF(!tb.n8 || tb.stack8 == 0, "8-wide stack bound %u", tb.stack8);
    cmp_stats cs = {0};
    int fail = 0;
    for (int i = 0; i < 60 && !fail; i++) {
        trace_ray r;
        if (i < 30) {
            /* through the duplicates: a 10k-way tie, smallest index wins */
            r = (trace_ray){{(float)(test_randf(&s) - 0.5), (float)(test_randf(&s) - 0.7), 5}, {0, 0, -1}, INFINITY};
            for (int k = 0; k < 3; k++)
                r.o[k] -= (float)m.offset[k];
            trace_hit h;
            if (trace_closest(&tb, &r, &h, NULL) && h.tri != 0 && h.tri < ndup) {
                fail = 1;
                snprintf(cs.msg, sizeof cs.msg, "tie resolved to %u, not 0", h.tri);
                break;
            }
        } else {
            rand_ray(&m, &s, mesh_scale(&m), &r);
        }
        fail = check_ray(&m, &tb, &r, mesh_scale(&m), &cs);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
}

static void t_deep_10k_duplicates(void) { deep_case(10000, 50, 1); }
static void t_deep_at_stack_limit(void)
{
    deep_case(0, TRACE_STACK, 0); /* depth TRACE_STACK: the stack path */
    if (!test_failed())
        deep_case(0, TRACE_STACK + 1, 1);
    if (!test_failed())
        deep_case(3 * TRACE_STACK, 3, 1);
}

/* The spine of mk_spine: trace_bvh's stack2 must be exactly k, and the
 * walks agree with brute force on both sides of TRACE_STACK. */
static void spine_case(uint32_t k, int mirror)
{
    uint64_t s = 77 + k;
    mesh_t m;
    bvh_t t;
    char err[256];
    CHECKF(mk_spine(k, mirror, s, &m, &t, err, sizeof err) == 0, "%s", err);
    s++; /* ray stream distinct from the mesh's */
    trace_bvh tb;
    CHECKF(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0, "%s", err);
    CHECKF(tb.stack2 == k, "stack bound %u for a spine of %u", tb.stack2, k);
    /* mirrored, the spine child comes first in every wide node, so the any-hit
     * wide walks keep an entry per wide level: long spines exceed their stacks
     * (the 4-wide any-hit walk then runs the binary one, the 8-wide the 4-wide) */
    CHECKF(!mirror || k < 1000 || tb.stack4_any > TRACE_STACK4_ANY, "any-hit bound %u",
           tb.stack4_any);
    CHECKF(!mirror || k < 1000 || !tb.n8 || tb.stack8_any > TRACE_STACK8_ANY,
           "8-wide any-hit bound %u", tb.stack8_any);
    const char *want = k <= TRACE_STACK ? "bvh2" : "bvh2-stackless";
    CHECK(!strcmp(trace_walk_kind(&tb, 0, 0), want) && !strcmp(trace_walk_kind(&tb, 0, 1), want));
    cmp_stats cs = {0};
    int fail = check_rand_rays(&m, &tb, s, 400, &cs);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
}

static void t_stack_bound_spine(void)
{
    spine_case(1, 0);
    if (!test_failed())
        spine_case(TRACE_STACK, 0); /* the fixed stack exactly full */
    if (!test_failed())
        spine_case(TRACE_STACK + 1, 0); /* stackless */
    if (!test_failed())
        spine_case(1000, 1); /* the wide any-hit fallbacks */
}

/* The 10k-duplicates scene with a real builder, when present. */
static void t_duplicates_scene(void)
{
    const char *path = test_scene("hard_duplicate_10k.obj");
    if (!path)
        SKIP("hard_duplicate_10k.obj not present");
    mesh_t m;
    char err[256];
    CHECKF(mesh_load_file(path, MESH_FMT_AUTO, NULL, &m, err, sizeof err) == 0, "%s", err);
    bvh_t t;
    CHECK(caterpillar(&m, &t) == 0);
    trace_bvh tb;
    CHECKF(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0, "%s", err);
    cmp_stats cs = {0};
    int fail = check_rand_rays(&m, &tb, 3, 40, &cs);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
}

/* Malformed trees are rejected with a message, not traced. */
static void t_bad_trees(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 4, 1, 0.5) == 0);
    bvh_t t;
    CHECK(caterpillar(&m, &t) == 0);
    trace_bvh tb;
    char err[256] = "";
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0);
    trace_bvh_free(&tb);
    t.nodes[2].right = 0; /* cycle */
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL && err[0]);
    CHECK(tb.n2 == NULL);
    t.nodes[2].right = 99; /* out of range */
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL);
    t.nodes[2].right = 4;
    t.nodes[1].left = 7; /* leaf range */
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL);
    t.nodes[1].left = 0;
    t.tris[0] = 17; /* triangle id */
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL);
    t.tris[0] = 0;
    t.nodes[3].lo[1] = NAN;
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL);
    t.nodes[3].lo[1] = 0;
    t.root = 50;
    CHECK(trace_bvh_build(&tb, &t, &m, err, sizeof err) == BVH_EINVAL);
    bvh_free(&t);
    mesh_free(&m);
}

/* Boxes too small for their triangles (a stale tree) are grown, not trusted. */
static void t_loose_boxes(void)
{
    mesh_t m;
    CHECK(mk_soup(&m, 300, 4, 0.3) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    trace_bvh_free(&tb);
    for (uint32_t i = 0; i < t.nnodes; i++)
        for (int k = 0; k < 3; k++)
            t.nodes[i].hi[k] = t.nodes[i].lo[k]; /* shrink every box to a corner */
    char err[256];
    CHECKF(trace_bvh_build(&tb, &t, &m, err, sizeof err) == 0, "%s", err);
    cmp_stats cs = {0};
    uint64_t s = 8;
    int fail = 0;
    for (int i = 0; i < 300 && !fail; i++) {
        trace_ray r;
        rand_ray(&m, &s, 1.0, &r);
        fail = check_ray(&m, &tb, &r, 1.0, &cs);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
    CHECKF(!fail, "%s", cs.msg);
}

/* One triangle: the root is a leaf. */
static void t_single_triangle(void)
{
    const double v[] = {1e6, 1e6, 1e6, 1e6 + 1, 1e6, 1e6, 1e6, 1e6 + 1, 1e6};
    const uint32_t idx[] = {0, 1, 2};
    mesh_t m;
    CHECK(mesh_from_doubles(v, 3, idx, 1, &m, NULL, 0) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    CHECK(tb.root_ref & TRACE_LEAF);
    cmp_stats cs = {0};
    uint64_t s = 2;
    for (int i = 0; i < 200; i++) {
        trace_ray r;
        rand_ray(&m, &s, 1.0, &r);
        CHECKF(check_ray(&m, &tb, &r, 1.0, &cs) == 0, "%s", cs.msg);
    }
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

/* Rays in the input's frame, 1e7 from the origin. */
static void t_world_rays(void)
{
    const double c[3] = {1e7, -1e7, 1e7};
    mesh_t m;
    CHECK(mk_sphere(&m, 32, 16, c, 1.0) == 0);
    bvh_t t;
    trace_bvh tb;
    CHECK(mk_tree(&m, BVH_BUILD_SAH_BINNED, 1, &t, &tb) == 0);
    const float rays[] = {1e7f + 5, -1e7f, 1e7f, -1, 0, 0, INFINITY, /* hits at t = 4 */
                          1e7f + 5, -1e7f, 1e7f, -2, 0, 0, INFINITY, /* t = 2 */
                          1e7f + 5, -1e7f, 1e7f, -1, 0, 0, 3.5f,     /* tmax too short */
                          1e7f + 5, -1e7f + 3, 1e7f, -1, 0, 0, INFINITY, /* passes by */
                          NAN, 0, 0, 1, 0, 0, INFINITY};
    int32_t tri[5];
    float tt[5];
    char err[256];
    CHECK(trace_world_rays(&tb, &m, rays, 5, 0, tri, tt, err, sizeof err) == 0);
    CHECKF(tri[0] >= 0 && fabsf(tt[0] - 4.0f) < 2e-3f, "tri %d t %g", tri[0], tt[0]);
    CHECKF(tri[1] == tri[0] && fabsf(tt[1] - 2.0f) < 1e-3f, "t %g", tt[1]);
    CHECK(tri[2] == -1 && isinf(tt[2]) && tri[3] == -1 && isinf(tt[3]) && tri[4] == -1);
    CHECK(trace_world_rays(&tb, &m, rays, 5, 1, tri, tt, err, sizeof err) == 0);
    CHECK(tri[0] == 0 && tri[1] == 0 && tri[2] == -1 && tri[3] == -1 && tri[4] == -1);
    CHECK(isfinite(tt[0]) && isinf(tt[2]));
    CHECK(trace_world_rays(&tb, &m, rays, 0, 0, tri, tt, err, sizeof err) == 0);
    trace_bvh_free(&tb);
    bvh_free(&t);
    mesh_free(&m);
}

static const test_case cases[] = {
    {"random_sphere", t_random_sphere},
    {"random_cube", t_random_cube},
    {"random_soup", t_random_soup},
    {"random_grid", t_random_grid},
    {"random_scenes", t_random_scenes},
    {"camera_rays", t_camera_rays},
    {"watertight_sphere", t_watertight_sphere},
    {"watertight_cube", t_watertight_cube},
    {"anyhit_equals_closest", t_anyhit},
    {"counters", t_counters},
    {"avx2_path", t_avx2_path},
    {"edge_rays", t_edge_rays},
    {"axes_and_signs", t_axes_and_signs},
    {"degenerate_never_hit", t_degenerate},
    {"deep_10k_duplicates", t_deep_10k_duplicates},
    {"deep_at_stack_limit", t_deep_at_stack_limit},
    {"stack_bound_spine", t_stack_bound_spine},
    {"duplicates_scene_caterpillar", t_duplicates_scene},
    {"bad_trees", t_bad_trees},
    {"loose_boxes", t_loose_boxes},
    {"single_triangle", t_single_triangle},
    {"world_rays", t_world_rays},
    {NULL, NULL},
};

TEST_MAIN(cases)
