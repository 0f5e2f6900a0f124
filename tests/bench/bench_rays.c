/* bench_rays.c - the bench's camera and shadow rays, and the timed loops that
 * cast a ray set through our tracer. See bench_rays.h. */
#include "bench_rays.h"

#include "build.h"
#include "bvh.h"
#include "camera.h"
#include "render.h"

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

/* 1 when the default outside view sees only an enclosure: rays from the box
 * centre along all six axis directions hit the geometry, and the primary
 * rays of the outside view (sampled on a 64 x 48 grid) hit at most one in a
 * thousand of the triangles. A game map inside its sky box passes (the view
 * sees a dozen sky triangles); a closed model such as a sphere or a statue
 * encloses its centre too but shows the camera a good share of itself. */
static int sees_only_enclosure(const mesh_t *m, const trace_bvh *tb, double fov)
{
    for (int a = 0; a < 6; a++) {
        trace_ray r = {{0, 0, 0}, {0, 0, 0}, INFINITY};
        for (int k = 0; k < 3; k++)
            r.o[k] = (float)(0.5 * (m->lo[k] + m->hi[k]) - m->offset[k]);
        r.d[a / 2] = (a & 1) ? -1.0f : 1.0f;
        trace_hit h;
        if (!trace_closest(tb, &r, &h, NULL))
            return 0;
    }
    enum { SW = 64, SH = 48 };
    double eye[3], target[3], up[3];
    camera cam;
    camera_default_view(m, fov, SW, SH, eye, target, up);
    if (camera_init(&cam, eye, target, up, fov, SW, SH, m->offset, NULL, 0))
        return 0;
    unsigned char *seen = calloc(m->ntris / 8 + 1, 1);
    if (!seen)
        return 0;
    size_t distinct = 0;
    for (uint32_t y = 0; y < SH; y++)
        for (uint32_t x = 0; x < SW; x++) {
            trace_ray r;
            trace_hit h;
            camera_ray(&cam, x, y, &r);
            if (trace_closest(tb, &r, &h, NULL) && !(seen[h.tri / 8] & (1u << (h.tri % 8)))) {
                seen[h.tri / 8] |= (unsigned char)(1u << (h.tri % 8));
                distinct++;
            }
        }
    free(seen);
    return distinct > 0 && distinct * 1000 <= m->ntris;
}

/* The inside view (see bench_rays.h): eye and light in the input's frame. */
static void interior_view(const mesh_t *m, double eye[3], double target[3], double up[3],
                          double light[3])
{
    int lng = 0, sht = 0;
    for (int k = 1; k < 3; k++) {
        if (m->hi[k] - m->lo[k] > m->hi[lng] - m->lo[lng])
            lng = k;
        if (m->hi[k] - m->lo[k] < m->hi[sht] - m->lo[sht])
            sht = k;
    }
    if (sht == lng)
        sht = (lng + 1) % 3; /* a cube: any other axis */
    for (int k = 0; k < 3; k++) {
        eye[k] = light[k] = 0.5 * (m->lo[k] + m->hi[k]);
        target[k] = eye[k] + (k == lng);
        up[k] = k == sht;
    }
    light[sht] += 0.25 * (m->hi[sht] - m->lo[sht]);
}

int bench_make_rays(const mesh_t *m, const trace_bvh *tb, int w, int h, bench_rays *out)
{
    memset(out, 0, sizeof *out);
    render_params rp;
    render_params_default(&rp);
    double fov = rp.fov_deg > 0 ? rp.fov_deg : 45.0, eye[3], target[3], up[3], light[3];
    out->interior = sees_only_enclosure(m, tb, fov);
    if (out->interior) {
        fov = BENCH_INTERIOR_FOV;
        interior_view(m, eye, target, up, light);
    } else {
        camera_default_view(m, fov, (uint32_t)w, (uint32_t)h, eye, target, up);
        render_default_light(m, light); /* the renderer's (render.h) */
    }
    camera cam;
    if (camera_init(&cam, eye, target, up, fov, (uint32_t)w, (uint32_t)h, m->offset, NULL, 0))
        return -1;
    for (int k = 0; k < 3; k++)
        light[k] -= m->offset[k]; /* into the mesh frame */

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
        trace_ray ray;
        ray_at(out, i, &ray);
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

void bench_trace_set(const trace_bvh *tb, const bench_rays *rs, bench_path path, int count,
                     int32_t *tri, float *t, bench_trace_res *out)
{
    static const trace_fn closest[3] = {trace_closest, trace_closest4, trace_closest_bvh4};
    static const trace_fn occluded[3] = {trace_occluded, trace_occluded4, trace_occluded_bvh4};
    trace_fn cl = closest[path], oc = occluded[path];
    memset(out, 0, sizeof *out);
    double t0 = bench_cpu_now();
    for (size_t i = 0; i < rs->nprimary; i++) {
        trace_ray ray;
        trace_hit h;
        ray_at(rs, i, &ray);
        int got = cl(tb, &ray, &h, count ? &out->prim : NULL);
        out->hits += (size_t)got;
        if (tri) {
            tri[i] = got ? (int32_t)h.tri : -1;
            t[i] = got ? h.t : INFINITY;
        }
    }
    out->prim_sec = bench_cpu_now() - t0;
    t0 = bench_cpu_now();
    for (size_t i = rs->nprimary; i < rs->n; i++) {
        trace_ray ray;
        trace_hit h;
        ray_at(rs, i, &ray);
        int got = oc(tb, &ray, &h, count ? &out->shadow : NULL);
        out->occluded += (size_t)got;
        if (tri) {
            tri[i] = got ? 0 : -1;
            t[i] = got ? 0.0f : INFINITY;
        }
    }
    out->shadow_sec = bench_cpu_now() - t0;
}

typedef struct timed_ctx {
    const trace_bvh *tb;
    const bench_rays *rs;
    bench_path path;
    bench_trace_res last;
} timed_ctx;

static void timed_pass(void *ctx, double *prim_sec, double *shadow_sec)
{
    timed_ctx *c = ctx;
    bench_trace_set(c->tb, c->rs, c->path, 0, NULL, NULL, &c->last);
    *prim_sec = c->last.prim_sec;
    *shadow_sec = c->last.shadow_sec;
}

void bench_trace_timed(const trace_bvh *tb, const bench_rays *rs, bench_path path, double min_sec,
                       bench_trace_res *out)
{
    timed_ctx c;
    memset(&c, 0, sizeof c);
    c.tb = tb;
    c.rs = rs;
    c.path = path;
    double a, b;
    int k = bench_repeat(timed_pass, &c, min_sec, &a, &b);
    memset(out, 0, sizeof *out);
    out->prim_sec = a;
    out->shadow_sec = b;
    out->hits = c.last.hits;
    out->occluded = c.last.occluded;
    out->loops = k;
}
