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
#include <stddef.h>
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
#define TRACE_CULL (1.0f + 1.0f / 1024.0f)

/* Ize 2013: far slab distances are scaled by 1 + 2*gamma(3), gamma(n) =
 * n*u / (1 - n*u), u = 2^-24. 1 + 2*gamma(3) = 1 + 3.58e-7 is not a float;
 * the next float above it, 1 + 2^-21, keeps the test conservative. The
 * scaling is applied to the inverse direction used for far planes (invf),
 * which saves a multiplication per box: fl(fl(f - o) * fl(inv * s)) carries
 * as many roundings as fl(fl(fl(f - o) * inv) * s), so the bound is the same
 * (the far distance is at least (1 - u)^4 (1 + 2^-21) times the true one,
 * the near at most (1 + u)^3 times: (1 + 2^-21) > (1 + u)^3 / (1 - u)^4). */
#define TRACE_IZE_SCALE (1.0f + 1.0f / 2097152.0f)

/* Per-ray state shared by every traversal. */
typedef struct trace_rs {
    /* x, y, z in [0..2]; [3] is room for the 8-wide set-up's four-lane
     * stores (trace_wide8.c) and is not read as a coordinate */
    float o[4];        /* origin */
    float d[4];        /* direction (possibly rescaled, see texp) */
    float inv[4];      /* 1 / d per axis (+-inf for a zero component): near planes */
    float invf[4];     /* inv * TRACE_IZE_SCALE: far planes (see above) */
    int neg[3];        /* 1 where d < 0 (or is -0): the near slab plane is hi */
    unsigned kx, ky, kz; /* watertight test: kz the dominant axis of d */
    float okx, oky, okz; /* o[kx], o[ky], o[kz] */
    float sx, sy, sz;  /* shear constants */
    float tmax;        /* interval end in internal units */
    int texp;          /* caller's t = ldexpf(internal t, texp); 0 unless rescaled */
} trace_rs;

/* The exponent e (of 2^e) that rescales a direction whose largest component
 * magnitude is maxabs into [0.5, 1) (trace_tri.c). */
int trace_rs_rescale_exp(float maxabs);

/* The three edge functions of the watertight test. */
typedef struct trace_edges {
    float u, v, w;
} trace_edges;

/* Edge functions in double for the case where one is exactly 0 (trace_tri.c);
 * returned by value so that callers keep theirs in registers. */
trace_edges trace_tri_edges_double(float ax, float ay, float bx, float by, float cx, float cy);

#if defined(__GNUC__)
#define TRACE_UNLIKELY(x) __builtin_expect(!!(x), 0)
#define TRACE_PREFETCH(p) __builtin_prefetch(p)
#else
#define TRACE_UNLIKELY(x) (x)
#define TRACE_PREFETCH(p) ((void)(p))
#endif

/* The watertight test's axes and shear constants of s, from its o, d, inv
 * and neg: kz the dominant axis of d, kx and ky the next two in cyclic order,
 * swapped when d[kz] < 0 (keeps the winding; d[kz] is not 0, so its sign is
 * that of inv[kz]). Indexes the arrays rather than selecting among locals:
 * fewer instructions per ray. */
TRACE_INLINE void trace_rs_shear(trace_rs *s)
{
    const float ax = fabsf(s->d[0]), ay = fabsf(s->d[1]), az = fabsf(s->d[2]);
    const unsigned kz = ax >= ay ? (ax >= az ? 0 : 2) : (ay >= az ? 1 : 2);
    unsigned kx = kz == 2 ? 0 : kz + 1;
    unsigned ky = kx == 2 ? 0 : kx + 1;
    if (s->neg[kz]) {
        unsigned tmp = kx;
        kx = ky;
        ky = tmp;
    }
    s->kx = kx;
    s->ky = ky;
    s->kz = kz;
    s->okx = s->o[kx];
    s->oky = s->o[ky];
    s->okz = s->o[kz];
    s->sz = s->inv[kz];
    s->sx = s->d[kx] * s->sz;
    s->sy = s->d[ky] * s->sz;
}

/* Fills s from r; returns 0 when the ray can hit nothing (NaN/Inf in o or d,
 * zero direction, tmax NaN or negative). The 8-wide walks fill s with the
 * same values from SSE lanes (trace_wide8.c, rs8_init). */
TRACE_INLINE int trace_rs_init(trace_rs *s, const trace_ray *r)
{
    /* One load per field (volatile keeps the compiler from merging two into
     * an 8-byte load): callers write rays field by field just before the
     * call, and a load spanning two such stores cannot be forwarded from the
     * store buffer (a stall of ~a dozen cycles per ray on this Zen CPU;
     * measured: 8-wide any-hit walk 12-35 % slower with merged loads). */
    const volatile float *ro = r->o, *rd = r->d;
    const float ox = ro[0], oy = ro[1], oz = ro[2];
    float dx = rd[0], dy = rd[1], dz = rd[2], tmax = *(const volatile float *)&r->tmax;
    /* x - x is 0 for finite x and NaN for NaN or +-inf */
    float fin = (ox - ox) + (oy - oy) + (oz - oz) + (dx - dx) + (dy - dy) + (dz - dz);
    const float ax = fabsf(dx), ay = fabsf(dy), az = fabsf(dz);
    float m = ax > ay ? ax : ay;
    m = az > m ? az : m;
    if (!(fin == 0.0f) || !(m > 0.0f) || !(tmax >= 0.0f))
        return 0;
    int texp = 0;
    if (TRACE_UNLIKELY(m < 1.0f / 65536.0f || m > 65536.0f)) {
        /* Scale d by 2^-e so that max |d| lies in [0.5, 1): exact, and keeps
         * 1/d and the shear constants finite. A hit at internal t is at
         * caller t * 2^-e. */
        int e = trace_rs_rescale_exp(m);
        dx = ldexpf(dx, -e);
        dy = ldexpf(dy, -e);
        dz = ldexpf(dz, -e);
        tmax = ldexpf(tmax, e);
        texp = -e;
    }
    const float ix = 1.0f / dx, iy = 1.0f / dy, iz = 1.0f / dz;
    s->o[0] = ox, s->o[1] = oy, s->o[2] = oz;
    s->d[0] = dx, s->d[1] = dy, s->d[2] = dz;
    s->inv[0] = ix, s->inv[1] = iy, s->inv[2] = iz;
    s->invf[0] = ix * TRACE_IZE_SCALE, s->invf[1] = iy * TRACE_IZE_SCALE;
    s->invf[2] = iz * TRACE_IZE_SCALE;
    s->neg[0] = ix < 0.0f, s->neg[1] = iy < 0.0f, s->neg[2] = iz < 0.0f; /* 1 / -0 = -inf */
    s->tmax = tmax;
    s->texp = texp;
    trace_rs_shear(s);
    return 1;
}

/* Watertight test of the stored triangle r (TRACE_TRI_FLOATS, trace.h; no
 * backface culling). On a hit with 0 <= t <= tlim writes t and the
 * barycentrics of vertex 1 (u) and vertex 2 (w) and returns 1. */
TRACE_INLINE int trace_tri_hit(const trace_rs *s, const float *r, float tlim, float *t, float *u,
                                float *w)
{
    const float *px = r + 4 * (size_t)s->kx, *py = r + 4 * (size_t)s->ky,
                *pz = r + 4 * (size_t)s->kz;
    const float ax0 = px[0] - s->okx, ay0 = py[0] - s->oky, az0 = pz[0] - s->okz;
    const float bx0 = px[1] - s->okx, by0 = py[1] - s->oky, bz0 = pz[1] - s->okz;
    const float cx0 = px[2] - s->okx, cy0 = py[2] - s->oky, cz0 = pz[2] - s->okz;
    const float ax = ax0 - s->sx * az0, ay = ay0 - s->sy * az0;
    const float bx = bx0 - s->sx * bz0, by = by0 - s->sy * bz0;
    const float cx = cx0 - s->sx * cz0, cy = cy0 - s->sy * cz0;
    float eu = cx * by - cy * bx;
    float ev = ax * cy - ay * cx;
    float ew = bx * ay - by * ax;
    if (TRACE_UNLIKELY((eu == 0.0f) | (ev == 0.0f) | (ew == 0.0f))) {
        trace_edges e = trace_tri_edges_double(ax, ay, bx, by, cx, cy);
        eu = e.u, ev = e.v, ew = e.w;
    }
    /* Accepted when the edge functions have one sign (not all zero), det is
     * not 0 and 0 <= t <= tlim. Evaluated without branches (a miss is the
     * common case and its reason unpredictable): one branch at the end. */
    int neg = (eu < 0.0f) | (ev < 0.0f) | (ew < 0.0f);
    int pos = (eu > 0.0f) | (ev > 0.0f) | (ew > 0.0f);
    const float det = eu + ev + ew;
    const float T = eu * (s->sz * az0) + ev * (s->sz * bz0) + ew * (s->sz * cz0);
    const float rcp = 1.0f / det;
    const float tt = T * rcp;
    if (!(!(neg & pos) & (det != 0.0f) & (tt >= 0.0f) & (tt <= tlim)))
        return 0;
    *t = tt + 0.0f; /* -0 -> +0 */
    *u = ev * rcp;
    *w = ew * rcp;
    return 1;
}

#if defined(__SSE2__) && !defined(TRACE_PORTABLE)
#include <emmintrin.h>
#define TRACE_TRI_SSE 1

/* Per-ray broadcast constants of trace_tri_hit1. */
typedef struct trace_tri1_consts {
    __m128 okx, oky, okz, sx, sy, sz;
} trace_tri1_consts;

TRACE_INLINE void trace_tri1_init(trace_tri1_consts *k, const trace_rs *s)
{
    k->okx = _mm_set1_ps(s->okx);
    k->oky = _mm_set1_ps(s->oky);
    k->okz = _mm_set1_ps(s->okz);
    k->sx = _mm_set1_ps(s->sx);
    k->sy = _mm_set1_ps(s->sy);
    k->sz = _mm_set1_ps(s->sz);
}

/* trace_tri_hit with the three vertices in the lanes of SSE registers: the
 * same operations on the same operands (the edge functions from lane
 * rotations: lane 0 = cx by - cy bx, lane 1 = ax cy - ay cx, lane 2 = bx ay -
 * by ax; det and T summed left to right), so the same answers. An edge
 * function exactly 0 goes through trace_tri_hit (double recomputation). */
TRACE_INLINE int trace_tri_hit1(const trace_rs *s, const trace_tri1_consts *k, const float *r,
                                 float tlim, float *t, float *u, float *w)
{
    const __m128 x0 = _mm_sub_ps(_mm_load_ps(r + 4 * (size_t)s->kx), k->okx);
    const __m128 y0 = _mm_sub_ps(_mm_load_ps(r + 4 * (size_t)s->ky), k->oky);
    const __m128 z0 = _mm_sub_ps(_mm_load_ps(r + 4 * (size_t)s->kz), k->okz);
    const __m128 x = _mm_sub_ps(x0, _mm_mul_ps(k->sx, z0)); /* ax bx cx */
    const __m128 y = _mm_sub_ps(y0, _mm_mul_ps(k->sy, z0)); /* ay by cy */
    const __m128 x1 = _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 0, 2, 1)); /* bx cx ax */
    const __m128 y1 = _mm_shuffle_ps(y, y, _MM_SHUFFLE(3, 0, 2, 1));
    const __m128 x2 = _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 1, 0, 2)); /* cx ax bx */
    const __m128 y2 = _mm_shuffle_ps(y, y, _MM_SHUFFLE(3, 1, 0, 2));
    const __m128 e = _mm_sub_ps(_mm_mul_ps(x2, y1), _mm_mul_ps(y2, x1)); /* eu ev ew */
    const __m128 zero = _mm_setzero_ps();
    if (TRACE_UNLIKELY(_mm_movemask_ps(_mm_cmpeq_ps(e, zero)) & 7))
        return trace_tri_hit(s, r, tlim, t, u, w);
    const int neg = _mm_movemask_ps(_mm_cmplt_ps(e, zero)) & 7;
    const int pos = _mm_movemask_ps(_mm_cmpgt_ps(e, zero)) & 7;
    const __m128 ev = _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 3, 3, 1));
    const __m128 ew = _mm_shuffle_ps(e, e, _MM_SHUFFLE(3, 3, 3, 2));
    const __m128 det = _mm_add_ss(_mm_add_ss(e, ev), ew);
    const __m128 p = _mm_mul_ps(e, _mm_mul_ps(k->sz, z0));
    const __m128 T = _mm_add_ss(_mm_add_ss(p, _mm_shuffle_ps(p, p, _MM_SHUFFLE(3, 3, 3, 1))),
                                _mm_shuffle_ps(p, p, _MM_SHUFFLE(3, 3, 3, 2)));
    const __m128 rcp = _mm_div_ss(_mm_set_ss(1.0f), det);
    const __m128 tt = _mm_mul_ss(T, rcp);
    const float tv = _mm_cvtss_f32(tt);
    if (!(!(neg && pos) & (_mm_cvtss_f32(det) != 0.0f) & (tv >= 0.0f) & (tv <= tlim)))
        return 0;
    *t = tv + 0.0f; /* -0 -> +0 */
    *u = _mm_cvtss_f32(_mm_mul_ss(ev, rcp));
    *w = _mm_cvtss_f32(_mm_mul_ss(ew, rcp));
    return 1;
}
#endif

#endif
