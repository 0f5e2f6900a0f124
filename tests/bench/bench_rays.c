/* bench_rays.c - the bench's camera and shadow rays, and the timed loops that
 * cast a ray set through our tracer. See bench_rays.h. */
#include "bench_rays.h"

#include "camera.h"
#include "render.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

int bench_make_rays(const mesh_t *m, const trace_bvh *tb, int w, int h, bench_rays *out)
{
    memset(out, 0, sizeof *out);
    render_params rp;
    render_params_default(&rp);
    double fov = rp.fov_deg > 0 ? rp.fov_deg : 45.0, eye[3], target[3], up[3], light[3];
    camera cam;
    camera_default_view(m, fov, (uint32_t)w, (uint32_t)h, eye, target, up);
    if (camera_init(&cam, eye, target, up, fov, (uint32_t)w, (uint32_t)h, m->offset, NULL, 0))
        return -1;
    /* The renderer's default light (render.h), in the mesh frame. */
    double r2 = 0;
    for (int k = 0; k < 3; k++) {
        double e = 0.5 * (m->hi[k] - m->lo[k]);
        r2 += e * e;
    }
    double r = sqrt(r2) > 0 ? sqrt(r2) : 1.0;
    const double ldir[3] = {0.5, 2.5, 1.5};
    for (int k = 0; k < 3; k++)
        light[k] = 0.5 * (m->lo[k] + m->hi[k]) + r * ldir[k] - m->offset[k];

    size_t np = (size_t)w * (size_t)h;
    out->r = malloc(2 * np * 7 * sizeof(float));
    if (!out->r)
        return -1;
    out->nprimary = np;
    size_t ns = 0;
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            trace_ray ray;
            camera_ray(&cam, (uint32_t)x, (uint32_t)y, &ray);
            float *q = out->r + 7 * ((size_t)y * w + x);
            memcpy(q, ray.o, sizeof ray.o);
            memcpy(q + 3, ray.d, sizeof ray.d);
            q[6] = ray.tmax;
        }
    for (size_t i = 0; i < np; i++) { /* shadow rays of the robust tracer's hits */
        const float *q = out->r + 7 * i;
        trace_ray ray = {{q[0], q[1], q[2]}, {q[3], q[4], q[5]}, q[6]};
        trace_hit hit;
        if (!trace_closest(tb, &ray, &hit, NULL))
            continue;
        trace_ray sr;
        double nview[3], l[3];
        render_shadow_ray(m, &hit, ray.d, light, &sr, nview, l);
        float *s = out->r + 7 * (np + ns++);
        memcpy(s, sr.o, sizeof sr.o);
        memcpy(s + 3, sr.d, sizeof sr.d);
        s[6] = sr.tmax;
    }
    out->n = np + ns;
    return 0;
}

void bench_trace_set(const trace_bvh *tb, const bench_rays *rs, bench_path path, int count,
                     int32_t *tri, float *t, bench_trace_res *out)
{
    memset(out, 0, sizeof *out);
    int (*closest)(const trace_bvh *, const trace_ray *, trace_hit *, trace_counters *) =
        path == BENCH_FAST ? trace_closest4 : trace_closest;
    int (*occluded)(const trace_bvh *, const trace_ray *, trace_hit *, trace_counters *) =
        path == BENCH_FAST ? trace_occluded4 : trace_occluded;
    double t0 = bench_now();
    for (size_t i = 0; i < rs->nprimary; i++) {
        const float *r = rs->r + 7 * i;
        trace_ray ray = {{r[0], r[1], r[2]}, {r[3], r[4], r[5]}, r[6]};
        trace_hit h;
        int got = closest(tb, &ray, &h, count ? &out->prim : NULL);
        out->hits += (size_t)got;
        if (tri) {
            tri[i] = got ? (int32_t)h.tri : -1;
            t[i] = got ? h.t : INFINITY;
        }
    }
    out->prim_sec = bench_now() - t0;
    t0 = bench_now();
    for (size_t i = rs->nprimary; i < rs->n; i++) {
        const float *r = rs->r + 7 * i;
        trace_ray ray = {{r[0], r[1], r[2]}, {r[3], r[4], r[5]}, r[6]};
        trace_hit h;
        int got = occluded(tb, &ray, &h, count ? &out->shadow : NULL);
        out->occluded += (size_t)got;
        if (tri) {
            tri[i] = got ? 0 : -1;
            t[i] = got ? 0.0f : INFINITY;
        }
    }
    out->shadow_sec = bench_now() - t0;
}

void bench_trace_timed(const trace_bvh *tb, const bench_rays *rs, bench_path path, double min_sec,
                       bench_trace_res *out)
{
    bench_trace_res acc, one;
    memset(&acc, 0, sizeof acc);
    int k = 0;
    do {
        bench_trace_set(tb, rs, path, 0, NULL, NULL, &one);
        acc.prim_sec += one.prim_sec;
        acc.shadow_sec += one.shadow_sec;
        acc.hits = one.hits;
        acc.occluded = one.occluded;
        k++;
    } while (acc.prim_sec + acc.shadow_sec < min_sec && k < 1000000);
    acc.prim_sec /= k;
    acc.shadow_sec /= k;
    acc.loops = k;
    *out = acc;
}
