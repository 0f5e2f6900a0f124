/* trace_tri.h - internal to the tracer: per-ray setup and the watertight
 * ray/triangle test (Woop, Benthin, Wald, "Watertight Ray/Triangle
 * Intersection", JCGT 2013), inline because it sits in every traversal loop.
 *
 * The test translates the vertices to the ray origin, shears them so the ray
 * becomes the +z axis (kz = dominant axis of d), and evaluates the three 2D
 * edge functions U, V, W at the origin. A vertex shared by two triangles is
 * transformed identically in both, and an edge's function in one triangle is
 * the exact negation of the other's, so a ray through a shared edge or vertex
 * is inside at least one of them. When an edge function is exactly 0 it is
 * recomputed in double (products of floats are exact there), as the paper
 * prescribes. No floating-point contraction (FMA) may be applied: it would
 * break that symmetry (GCC does not contract in ISO C mode; clang is told so
 * below). */
#ifndef BVH_TRACE_TRI_H
#define BVH_TRACE_TRI_H

#include <math.h>
#include <stdint.h>

#include "trace.h"

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#if defined(__GNUC__)
#define TRACE_INLINE static inline __attribute__((always_inline))
#else
#define TRACE_INLINE static inline
#endif

/* Culling slack: a box is skipped only when it starts beyond
 * best_t * TRACE_CULL, and a triangle is accepted only when its own bounding
 * box passes the slab test up to t * TRACE_CULL. Together these make the
 * accepted set, and so the (t, index)-smallest hit, independent of the
 * traversal order and layout (see trace_common.h). */
#define TRACE_CULL (1.0f + 1.0f / 4096.0f)

/* Per-ray state shared by every traversal. */
typedef struct trace_rs {
    float o[3];        /* origin */
    float d[3];        /* direction (possibly rescaled, see tscale) */
    float inv[3];      /* 1 / d per axis (+-inf for a zero component) */
    int neg[3];        /* 1 where d < 0 (or is -0): the near slab plane is hi */
    int kx, ky, kz;    /* watertight test: kz the dominant axis of d */
    float sx, sy, sz;  /* shear constants */
    float tmax;        /* interval end in internal units */
    int texp;          /* caller's t = ldexpf(internal t, texp); 0 unless rescaled */
} trace_rs;

/* Rescales an extreme direction by a power of two (trace_tri.c). */
void trace_rs_rescale(trace_rs *s, float maxabs);

/* Edge functions in double for the case where one is exactly 0 (trace_tri.c). */
void trace_tri_edges_double(float ax, float ay, float bx, float by, float cx, float cy, float *u,
                            float *v, float *w);

/* Fills s from r; returns 0 when the ray can hit nothing (NaN/Inf in o or d,
 * zero direction, tmax NaN or negative). */
TRACE_INLINE int trace_rs_init(trace_rs *s, const trace_ray *r)
{
    /* x - x is 0 for finite x and NaN for NaN or +-inf */
    float fin = (r->o[0] - r->o[0]) + (r->o[1] - r->o[1]) + (r->o[2] - r->o[2]) +
                (r->d[0] - r->d[0]) + (r->d[1] - r->d[1]) + (r->d[2] - r->d[2]);
    float ax = fabsf(r->d[0]), ay = fabsf(r->d[1]), az = fabsf(r->d[2]);
    float m = ax > ay ? ax : ay;
    m = az > m ? az : m;
    if (!(fin == 0.0f) || !(m > 0.0f) || !(r->tmax >= 0.0f))
        return 0;
    for (int k = 0; k < 3; k++) {
        s->o[k] = r->o[k];
        s->d[k] = r->d[k];
    }
    s->tmax = r->tmax;
    s->texp = 0;
    if (m < 1.0f / 65536.0f || m > 65536.0f) {
        trace_rs_rescale(s, m);
        ax = fabsf(s->d[0]), ay = fabsf(s->d[1]), az = fabsf(s->d[2]);
    }
    for (int k = 0; k < 3; k++) {
        s->inv[k] = 1.0f / s->d[k];
        s->neg[k] = s->inv[k] < 0.0f; /* 1 / -0 = -inf */
    }
    int kz = ax >= ay ? (ax >= az ? 0 : 2) : (ay >= az ? 1 : 2);
    int kx = kz == 2 ? 0 : kz + 1;
    int ky = kx == 2 ? 0 : kx + 1;
    if (s->d[kz] < 0.0f) {
        int tmp = kx;
        kx = ky;
        ky = tmp;
    }
    s->kx = kx;
    s->ky = ky;
    s->kz = kz;
    s->sz = s->inv[kz];
    s->sx = s->d[kx] * s->sz;
    s->sy = s->d[ky] * s->sz;
    return 1;
}

/* Watertight test of the triangle with vertices v[0..8] (no backface culling).
 * On a hit with 0 <= t <= tlim writes t and the barycentrics of v1 (u) and
 * v2 (w) and returns 1. */
TRACE_INLINE int trace_tri_hit(const trace_rs *s, const float *v, float tlim, float *t, float *u,
                                float *w)
{
    const int kx = s->kx, ky = s->ky, kz = s->kz;
    const float ax0 = v[kx] - s->o[kx], ay0 = v[ky] - s->o[ky], az0 = v[kz] - s->o[kz];
    const float bx0 = v[3 + kx] - s->o[kx], by0 = v[3 + ky] - s->o[ky], bz0 = v[3 + kz] - s->o[kz];
    const float cx0 = v[6 + kx] - s->o[kx], cy0 = v[6 + ky] - s->o[ky], cz0 = v[6 + kz] - s->o[kz];
    const float ax = ax0 - s->sx * az0, ay = ay0 - s->sy * az0;
    const float bx = bx0 - s->sx * bz0, by = by0 - s->sy * bz0;
    const float cx = cx0 - s->sx * cz0, cy = cy0 - s->sy * cz0;
    float eu = cx * by - cy * bx;
    float ev = ax * cy - ay * cx;
    float ew = bx * ay - by * ax;
    if (eu == 0.0f || ev == 0.0f || ew == 0.0f)
        trace_tri_edges_double(ax, ay, bx, by, cx, cy, &eu, &ev, &ew);
    if ((eu < 0.0f || ev < 0.0f || ew < 0.0f) && (eu > 0.0f || ev > 0.0f || ew > 0.0f))
        return 0;
    const float det = eu + ev + ew;
    if (det == 0.0f)
        return 0;
    const float T = eu * (s->sz * az0) + ev * (s->sz * bz0) + ew * (s->sz * cz0);
    const float rcp = 1.0f / det;
    const float tt = T * rcp;
    if (!(tt >= 0.0f && tt <= tlim))
        return 0;
    *t = tt + 0.0f; /* -0 -> +0 */
    *u = ev * rcp;
    *w = ew * rcp;
    return 1;
}

#endif
