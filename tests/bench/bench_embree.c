/* bench_embree.c - the Embree 3 side of the bench (Debian libembree-dev).
 *
 * The mesh is loaded with our own mesh_load_file, so Embree sees exactly the
 * triangles (float, mesh frame) our builders and tracer see. The device is
 * created with "threads=1"; that setting is process-wide, which is why Embree
 * runs in its own process and never next to our code.
 *
 *   bench_embree build FILE REPS
 *     (times: sec = process CPU seconds, wall = wall seconds)
 *     embree_commit: rtcCommitScene of a triangle geometry, quality MEDIUM
 *     embree_bvh:    rtcBuildBVH (MEDIUM, binary, leaf size 1) into our own
 *                    user nodes, then its SAH cost by OUR definition
 *                    (C_T = C_I = 1: (sum_inner SA + sum_leaf SA * n) / SA(root))
 *   bench_embree trace FILE RAYS REPS HITS
 *     embree_trace:  rtcIntersect1 on the primary rays, rtcOccluded1 on the
 *                    shadow rays of the bench ray file (each sample the mean of
 *                    passes over at least 50 ms of thread CPU time, as our
 *                    tracer's); hits written to HITS. */
#include <embree3/rtcore.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aabb.h"
#include "bench_mesh.h"
#include "bench_util.h"
#include "mesh.h"

static void on_error(void *user, enum RTCError code, const char *str)
{
    (void)user;
    fprintf(stderr, "bench_embree: embree error %d: %s\n", (int)code, str ? str : "");
}

static RTCDevice new_device(void)
{
    RTCDevice dev = rtcNewDevice("threads=1");
    if (!dev) {
        fprintf(stderr, "bench_embree: rtcNewDevice failed (error %d)\n",
                (int)rtcGetDeviceError(NULL));
        return NULL;
    }
    rtcSetDeviceErrorFunction(dev, on_error, NULL);
    return dev;
}

/* A committed scene with one triangle geometry; *commit_s gets the process
 * CPU time of rtcCommitScene alone (buffer copies are not timed), *commit_wall
 * its wall time. */
static RTCScene make_scene(RTCDevice dev, const mesh_t *m, double *commit_s, double *commit_wall)
{
    RTCScene sc = rtcNewScene(dev);
    rtcSetSceneBuildQuality(sc, RTC_BUILD_QUALITY_MEDIUM);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    rtcSetGeometryBuildQuality(g, RTC_BUILD_QUALITY_MEDIUM);
    float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                       3 * sizeof(float), m->nverts);
    unsigned *ix = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(unsigned), m->ntris);
    if (!v || !ix) {
        rtcReleaseGeometry(g);
        rtcReleaseScene(sc);
        return NULL;
    }
    memcpy(v, m->pos, 3 * sizeof(float) * (size_t)m->nverts);
    memcpy(ix, m->idx, 3 * sizeof(unsigned) * (size_t)m->ntris);
    rtcCommitGeometry(g);
    rtcAttachGeometryByID(sc, g, 0);
    rtcReleaseGeometry(g);
    double t0 = bench_cpu_process(), w0 = bench_now();
    rtcCommitScene(sc);
    *commit_s = bench_cpu_process() - t0;
    *commit_wall = bench_now() - w0;
    return sc;
}

/* ---- rtcBuildBVH into user nodes ---- */

typedef struct unode {
    float lo[3], hi[3];
    struct unode *child[2]; /* both NULL for a leaf */
    unsigned nprims;
} unode;

static void *cb_create_node(RTCThreadLocalAllocator a, unsigned n, void *user)
{
    (void)user;
    (void)n;
    unode *u = rtcThreadLocalAlloc(a, sizeof(unode), 16);
    memset(u, 0, sizeof *u);
    return u;
}

static void cb_set_children(void *node, void **children, unsigned n, void *user)
{
    (void)user;
    unode *u = node;
    for (unsigned i = 0; i < n && i < 2; i++)
        u->child[i] = children[i];
}

static void cb_set_bounds(void *node, const struct RTCBounds **b, unsigned n, void *user)
{
    (void)node;
    (void)b;
    (void)n;
    (void)user; /* boxes are recomputed bottom-up from the leaves below */
}

static void *cb_create_leaf(RTCThreadLocalAllocator a, const struct RTCBuildPrimitive *p, size_t n,
                            void *user)
{
    (void)user;
    unode *u = rtcThreadLocalAlloc(a, sizeof(unode), 16);
    memset(u, 0, sizeof *u);
    aabb_empty(u->lo, u->hi);
    for (size_t i = 0; i < n; i++) {
        float lo[3] = {p[i].lower_x, p[i].lower_y, p[i].lower_z};
        float hi[3] = {p[i].upper_x, p[i].upper_y, p[i].upper_z};
        aabb_grow(u->lo, u->hi, lo, hi);
    }
    u->nprims = (unsigned)n;
    return u;
}

/* Fills inner boxes bottom-up and evaluates the SAH cost (C_T = C_I = 1) with
 * an explicit stack (post-order). */
static double user_tree_cost(unode *root, size_t *nodes, unsigned *depth_out)
{
    size_t cap = 1024, len = 0;
    struct item {
        unode *n;
        unsigned depth;
        int state;
    } *st = malloc(cap * sizeof *st);
    double inner = 0, leaf = 0;
    unsigned maxd = 0;
    *nodes = 0;
    if (!st)
        return NAN;
    st[len++] = (struct item){root, 1, 0};
    while (len) {
        struct item *it = &st[len - 1];
        unode *u = it->n;
        if (!u->child[0]) { /* leaf */
            leaf += aabb_area(u->lo, u->hi) * u->nprims;
            maxd = it->depth > maxd ? it->depth : maxd;
            (*nodes)++;
            len--;
            continue;
        }
        if (it->state == 0) {
            it->state = 1;
            if (len + 2 > cap) {
                cap *= 2;
                void *ns = realloc(st, cap * sizeof *st);
                if (!ns) {
                    free(st);
                    return NAN;
                }
                st = ns;
                it = &st[len - 1];
            }
            unsigned d = it->depth + 1;
            for (int k = 0; k < 2; k++)
                if (u->child[k])
                    st[len++] = (struct item){u->child[k], d, 0};
            continue;
        }
        aabb_empty(u->lo, u->hi);
        for (int k = 0; k < 2; k++)
            if (u->child[k])
                aabb_grow(u->lo, u->hi, u->child[k]->lo, u->child[k]->hi);
        inner += aabb_area(u->lo, u->hi);
        (*nodes)++;
        len--;
    }
    free(st);
    *depth_out = maxd;
    double sa = aabb_area(root->lo, root->hi);
    return sa > 0 ? (inner + leaf) / sa : (double)root->nprims;
}

static int run_build_bvh(RTCDevice dev, const mesh_t *m, double *sec, double *wall, double *cost,
                         size_t *nodes, unsigned *depth)
{
    struct RTCBuildPrimitive *prims = malloc((size_t)m->ntris * sizeof *prims);
    if (!prims)
        return -1;
    for (uint32_t t = 0; t < m->ntris; t++) {
        float lo[3], hi[3];
        mesh_tri_bounds(m, t, lo, hi);
        prims[t] = (struct RTCBuildPrimitive){lo[0], lo[1], lo[2], 0, hi[0], hi[1], hi[2], t};
    }
    RTCBVH bvh = rtcNewBVH(dev);
    struct RTCBuildArguments a = rtcDefaultBuildArguments();
    a.buildQuality = RTC_BUILD_QUALITY_MEDIUM;
    a.maxBranchingFactor = 2;
    a.minLeafSize = 1;
    a.maxLeafSize = 1;
    a.traversalCost = 1.0f;
    a.intersectionCost = 1.0f;
    a.bvh = bvh;
    a.primitives = prims;
    a.primitiveCount = m->ntris;
    a.primitiveArrayCapacity = m->ntris;
    a.createNode = cb_create_node;
    a.setNodeChildren = cb_set_children;
    a.setNodeBounds = cb_set_bounds;
    a.createLeaf = cb_create_leaf;
    double t0 = bench_cpu_process(), w0 = bench_now();
    unode *root = rtcBuildBVH(&a);
    *sec = bench_cpu_process() - t0;
    *wall = bench_now() - w0;
    int rc = -1;
    if (root) {
        *cost = user_tree_cost(root, nodes, depth);
        rc = isnan(*cost) ? -1 : 0;
    }
    rtcReleaseBVH(bvh);
    free(prims);
    return rc;
}

static int cmd_build(const char *path, int reps)
{
    char name[256];
    mesh_t m;
    if (bench_load_mesh("bench_embree", path, &m, name, sizeof name))
        return 1;
    RTCDevice dev = new_device();
    if (!dev) {
        mesh_free(&m);
        return 1;
    }
    int status = 0;
    for (int r = 0; r < reps; r++) {
        double s = 0, w = 0;
        RTCScene sc = make_scene(dev, &m, &s, &w);
        if (!sc) {
            status = 1;
            break;
        }
        rtcReleaseScene(sc);
        bench_rec("embree_commit", "scene=%s tris=%u rep=%d sec=%.9g wall=%.9g", name, m.ntris, r,
                  s, w);
    }
    for (int r = 0; r < reps && !status; r++) {
        double s = 0, w = 0, cost = 0;
        size_t nodes = 0;
        unsigned depth = 0;
        if (run_build_bvh(dev, &m, &s, &w, &cost, &nodes, &depth)) {
            fprintf(stderr, "bench_embree: rtcBuildBVH failed on %s\n", path);
            status = 1;
            break;
        }
        bench_rec("embree_bvh",
                  "scene=%s tris=%u rep=%d sec=%.9g wall=%.9g cost=%.9g nodes=%zu "
                  "depth=%u",
                  name, m.ntris, r, s, w, cost, nodes, depth);
    }
    rtcReleaseDevice(dev);
    mesh_free(&m);
    return status;
}

/* One pass over the ray set: rtcIntersect1 on the primary rays, rtcOccluded1
 * on the shadow rays; seconds of each loop, results into tri / tt. */
typedef struct pass_ctx {
    RTCScene sc;
    const bench_rays *rs;
    int32_t *tri;
    float *tt;
    size_t hits, occl;
} pass_ctx;

static void trace_pass(void *pc, double *tp_out, double *ts_out)
{
    pass_ctx *c = pc;
    RTCScene sc = c->sc;
    const bench_rays *rs = c->rs;
    int32_t *tri = c->tri;
    float *tt = c->tt;
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    size_t hits = 0, occl = 0;
    double t0 = bench_cpu_now();
    for (size_t i = 0; i < rs->nprimary; i++) {
        const float *q = rs->r + 7 * i;
        struct RTCRayHit rh;
        rh.ray.org_x = q[0], rh.ray.org_y = q[1], rh.ray.org_z = q[2];
        rh.ray.dir_x = q[3], rh.ray.dir_y = q[4], rh.ray.dir_z = q[5];
        rh.ray.tnear = 0.0f;
        rh.ray.tfar = q[6];
        rh.ray.time = 0.0f;
        rh.ray.mask = 0xFFFFFFFFu;
        rh.ray.id = 0;
        rh.ray.flags = 0;
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(sc, &ctx, &rh);
        int h = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
        tri[i] = h ? (int32_t)rh.hit.primID : -1;
        tt[i] = h ? rh.ray.tfar : INFINITY;
        hits += (size_t)h;
    }
    *tp_out = bench_cpu_now() - t0;
    t0 = bench_cpu_now();
    for (size_t i = rs->nprimary; i < rs->n; i++) {
        const float *q = rs->r + 7 * i;
        struct RTCRay ray;
        ray.org_x = q[0], ray.org_y = q[1], ray.org_z = q[2];
        ray.dir_x = q[3], ray.dir_y = q[4], ray.dir_z = q[5];
        ray.tnear = 0.0f;
        ray.tfar = q[6];
        ray.time = 0.0f;
        ray.mask = 0xFFFFFFFFu;
        ray.id = 0;
        ray.flags = 0;
        rtcOccluded1(sc, &ctx, &ray);
        int h = ray.tfar == -INFINITY;
        tri[i] = h ? 0 : -1;
        tt[i] = h ? 0.0f : INFINITY;
        occl += (size_t)h;
    }
    *ts_out = bench_cpu_now() - t0;
    c->hits = hits;
    c->occl = occl;
}

static int cmd_trace(const char *path, const char *rays_path, int reps, const char *hits_path)
{
    char name[256];
    mesh_t m;
    bench_rays rs;
    if (bench_load_scene("bench_embree", path, rays_path, &m, &rs, name, sizeof name))
        return 1;
    RTCDevice dev = new_device();
    double commit = 0, commit_wall = 0;
    RTCScene sc = dev ? make_scene(dev, &m, &commit, &commit_wall) : NULL;
    int32_t *tri = malloc((rs.n ? rs.n : 1) * sizeof *tri);
    float *tt = malloc((rs.n ? rs.n : 1) * sizeof *tt);
    int status = 1;
    if (!sc || !tri || !tt)
        goto out;
    pass_ctx pc = {sc, &rs, tri, tt, 0, 0};
    for (int r = 0; r < reps; r++) {
        /* One sample: mean of passes over at least 50 ms (as our tracer's). */
        double tp, ts;
        int loops = bench_repeat(trace_pass, &pc, 0.05, &tp, &ts);
        bench_rec("embree_trace",
                  "scene=%s tris=%u rep=%d primary=%zu shadow=%zu prim_sec=%.9g "
                  "shadow_sec=%.9g hits=%zu occluded=%zu loops=%d",
                  name, m.ntris, r, rs.nprimary, rs.n - rs.nprimary, tp, ts, pc.hits, pc.occl,
                  loops);
    }
    status = bench_hits_write(hits_path, rs.n, tri, tt) ? 1 : 0;
    if (status)
        fprintf(stderr, "bench_embree: cannot write %s\n", hits_path);
out:
    if (sc)
        rtcReleaseScene(sc);
    if (dev)
        rtcReleaseDevice(dev);
    free(tri);
    free(tt);
    bench_rays_free(&rs);
    mesh_free(&m);
    return status;
}

int main(int argc, char **argv)
{
    if (argc == 4 && !strcmp(argv[1], "build"))
        return cmd_build(argv[2], atoi(argv[3]) > 0 ? atoi(argv[3]) : 5);
    if (argc == 6 && !strcmp(argv[1], "trace"))
        return cmd_trace(argv[2], argv[3], atoi(argv[4]) > 0 ? atoi(argv[4]) : 5, argv[5]);
    fprintf(stderr, "usage: bench_embree build FILE REPS\n"
                    "       bench_embree trace FILE RAYS REPS HITS\n");
    return 2;
}
