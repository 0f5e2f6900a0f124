/* bench_rays.c - the bench's camera and shadow rays, and the timed loops that
 * cast a ray set through our tracer. See bench_rays.h. */
#include "bench_rays.h"

#include "build.h"
#include "bvh.h"
#include "camera.h"
#include "render.h"
#include "render_views.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Ray i of a set as the tracer takes it. */
static void ray_at(const bench_rays *rs, size_t i, trace_ray *ray)
{
    const float *r = rs->r + 7 * i;
    *ray = (trace_ray){{r[0], r[1], r[2]}, {r[3], r[4], r[5]}, r[6]};
}

/* Appends ray r at slot i of the set. */
static void ray_put(bench_rays *rs, size_t i, const trace_ray *r)
{
    float *q = rs->r + 7 * i;
    memcpy(q, r->o, sizeof r->o);
    memcpy(q + 3, r->d, sizeof r->d);
    q[6] = r->tmax;
}

int bench_make_rays(const mesh_t *m, const trace_bvh *tb, int w, int h, bench_rays *out)
{
    memset(out, 0, sizeof *out);
    render_params rp;
    render_params_default(&rp);
    rp.width = (uint32_t)w;
    rp.height = (uint32_t)h;
    render_view views[RENDER_MAX_VIEWS];
    uint32_t nv = 0;
    if (render_pick_views(m, tb, &rp, views, &nv, NULL, 0))
        return -1;
    size_t per = (size_t)w * (size_t)h, np = per * nv;
    out->r = malloc(3 * np * 7 * sizeof(float));
    trace_hit *hits = malloc(np * sizeof *hits);
    if (!out->r || !hits) {
        free(hits);
        bench_rays_free(out);
        return -1;
    }
    out->nviews = nv;
    for (uint32_t v = 0; v < nv; v++) {
        camera cam;
        if (camera_init(&cam, views[v].eye, views[v].target, views[v].up, views[v].fov_deg,
                        (uint32_t)w, (uint32_t)h, m->offset, NULL, 0)) {
            free(hits);
            bench_rays_free(out);
            return -1;
        }
        out->ninside += (uint32_t)views[v].inside;
        for (int y = 0; y < h; y++)
            for (int x = 0; x < w; x++) {
                trace_ray ray;
                camera_ray(&cam, (uint32_t)x, (uint32_t)y, &ray);
                ray_put(out, v * per + (size_t)y * w + x, &ray);
            }
    }
    out->interior = views[0].inside;
    /* the renderer's bounce rays (same keys) and shadow rays of the robust
     * tracer's hits */
    size_t nd = 0, ns = 0;
    for (size_t i = 0; i < np; i++) {
        trace_ray ray;
        ray_at(out, i, &ray);
        if (trace_closest(tb, &ray, &hits[i], NULL))
            nd++;
    }
    size_t di = np, si = np + nd;
    for (size_t i = 0; i < np; i++) {
        if (hits[i].tri == UINT32_MAX)
            continue;
        trace_ray ray, br, sr;
        ray_at(out, i, &ray);
        uint32_t v = (uint32_t)(i / per);
        render_bounce_ray(m, &hits[i], ray.d, render_bounce_key(v, i % per, 1), &br);
        ray_put(out, di++, &br);
        double light[3], nview[3], l[3];
        for (int k = 0; k < 3; k++)
            light[k] = views[v].light[k] - m->offset[k]; /* into the mesh frame */
        render_shadow_ray(m, &hits[i], ray.d, light, &sr, nview, l);
        ray_put(out, si + ns++, &sr);
    }
    free(hits);
    out->nprimary = np + nd;
    out->ndiffuse = nd;
    out->n = np + nd + ns;
    return 0;
}

int bench_make_rays_default(const mesh_t *m, int w, int h, bench_rays *out, char *err,
                            size_t errlen)
{
    memset(out, 0, sizeof *out);
    bvh_build_opts bo;
    bvh_build_opts_default(&bo);
    bvh_t t;
    trace_bvh tb;
    int rc = -1;
    if (bvh_build(m, &bo, &t, err, errlen) == 0) {
        if (trace_bvh_build(&tb, &t, m, err, errlen) == 0) {
            rc = bench_make_rays(m, &tb, w, h, out);
            if (rc)
                snprintf(err, errlen, "out of memory making the rays");
            trace_bvh_free(&tb);
        }
        bvh_free(&t);
    }
    return rc;
}

const char *bench_path_name(bench_path path)
{
    return path == BENCH_FAST4 ? "fast4" : path == BENCH_FAST ? "fast" : "robust";
}

typedef int (*trace_fn)(const trace_bvh *, const trace_ray *, trace_hit *, trace_counters *);

/* One loop of the set: rays [lo, hi) closest-hit (cl) or any-hit (oc). */
static double trace_loop(const trace_bvh *tb, const bench_rays *rs, size_t lo, size_t hi,
                         trace_fn cl, trace_fn oc, trace_counters *cnt, size_t *hits, int32_t *tri,
                         float *t)
{
    double t0 = bench_cpu_now();
    for (size_t i = lo; i < hi; i++) {
        trace_ray ray;
        trace_hit h;
        ray_at(rs, i, &ray);
        int got = cl ? cl(tb, &ray, &h, cnt) : oc(tb, &ray, &h, cnt);
        *hits += (size_t)got;
        if (tri) {
            tri[i] = got ? (cl ? (int32_t)h.tri : 0) : -1;
            t[i] = got ? (cl ? h.t : 0.0f) : INFINITY;
        }
    }
    return bench_cpu_now() - t0;
}

void bench_trace_set(const trace_bvh *tb, const bench_rays *rs, bench_path path, int count,
                     int32_t *tri, float *t, bench_trace_res *out)
{
    static const trace_fn closest[3] = {trace_closest, trace_closest4, trace_closest_bvh4};
    static const trace_fn occluded[3] = {trace_occluded, trace_occluded4, trace_occluded_bvh4};
    trace_fn cl = closest[path], oc = occluded[path];
    memset(out, 0, sizeof *out);
    size_t ncam = rs->nprimary - rs->ndiffuse;
    out->cam_sec = trace_loop(tb, rs, 0, ncam, cl, NULL, count ? &out->cam : NULL, &out->cam_hits,
                              tri, t);
    out->diff_sec = trace_loop(tb, rs, ncam, rs->nprimary, cl, NULL, count ? &out->diff : NULL,
                               &out->diff_hits, tri, t);
    out->shadow_sec = trace_loop(tb, rs, rs->nprimary, rs->n, NULL, oc,
                                 count ? &out->shadow : NULL, &out->occluded, tri, t);
    out->prim_sec = out->cam_sec + out->diff_sec;
    out->hits = out->cam_hits + out->diff_hits;
    out->prim = out->cam;
    out->prim.rays += out->diff.rays;
    out->prim.nodes += out->diff.nodes;
    out->prim.tris += out->diff.tris;
    out->prim.packs += out->diff.packs;
}

void bench_trace_timed(const trace_bvh *tb, const bench_rays *rs, bench_path path, double min_sec,
                       bench_trace_res *out)
{
    double cam = 0, diff = 0, shadow = 0;
    int k = 0;
    bench_trace_res last;
    memset(&last, 0, sizeof last);
    do {
        bench_trace_set(tb, rs, path, 0, NULL, NULL, &last);
        cam += last.cam_sec, diff += last.diff_sec, shadow += last.shadow_sec;
        k++;
    } while (cam + diff + shadow < min_sec && k < 1000000);
    *out = last;
    out->cam_sec = cam / k;
    out->diff_sec = diff / k;
    out->shadow_sec = shadow / k;
    out->prim_sec = out->cam_sec + out->diff_sec;
    out->loops = k;
}
