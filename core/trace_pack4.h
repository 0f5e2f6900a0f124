/* trace_pack4.h - internal to the tracer: four-lane float vectors (SSE2
 * intrinsics when the compiler targets SSE2, otherwise a portable scalar
 * emulation of the same lane operations) and the watertight test of a pack
 * of four triangles, shared by the 4-wide (trace_wide.c) and 8-wide
 * (trace_wide8.c) traversals.
 *
 * The pack test performs, lane by lane, exactly the operations of
 * trace_tri_hit (trace_tri.h) in the same order, so it accepts the same
 * triangles with bit-identical t, u, v. Define TRACE_PORTABLE before the
 * first include to get the emulation on any CPU (tests do). */
#ifndef BVH_TRACE_PACK4_H
#define BVH_TRACE_PACK4_H

#include <math.h>
#include <stdint.h>

#include "trace.h"
#include "trace_common.h"

#if defined(__SSE2__) && !defined(TRACE_PORTABLE)
#include <emmintrin.h>
typedef __m128 v4;
typedef __m128 m4;
#define V4_KIND "bvh4-sse2"
static inline v4 v4_load(const float *p) { return _mm_load_ps(p); }
static inline v4 v4_set1(float x) { return _mm_set1_ps(x); }
static inline v4 v4_add(v4 a, v4 b) { return _mm_add_ps(a, b); }
static inline v4 v4_sub(v4 a, v4 b) { return _mm_sub_ps(a, b); }
static inline v4 v4_mul(v4 a, v4 b) { return _mm_mul_ps(a, b); }
static inline v4 v4_div(v4 a, v4 b) { return _mm_div_ps(a, b); }
/* maxps/minps return the second operand when either is NaN. */
static inline v4 v4_max(v4 cand, v4 acc) { return _mm_max_ps(cand, acc); }
static inline v4 v4_min(v4 cand, v4 acc) { return _mm_min_ps(cand, acc); }
static inline m4 v4_le(v4 a, v4 b) { return _mm_cmple_ps(a, b); }
static inline m4 v4_ge(v4 a, v4 b) { return _mm_cmpge_ps(a, b); }
static inline m4 v4_lt(v4 a, v4 b) { return _mm_cmplt_ps(a, b); }
static inline m4 v4_gt(v4 a, v4 b) { return _mm_cmpgt_ps(a, b); }
static inline m4 v4_eq(v4 a, v4 b) { return _mm_cmpeq_ps(a, b); }
static inline m4 v4_neq(v4 a, v4 b) { return _mm_cmpneq_ps(a, b); }
static inline m4 m4_or(m4 a, m4 b) { return _mm_or_ps(a, b); }
static inline m4 m4_and(m4 a, m4 b) { return _mm_and_ps(a, b); }
static inline m4 m4_andnot(m4 a, m4 b) { return _mm_andnot_ps(a, b); } /* ~a & b */
static inline int m4_bits(m4 a) { return _mm_movemask_ps(a); }
static inline void v4_store(float *p, v4 a) { _mm_storeu_ps(p, a); }
#else
/* Portable emulation: the same IEEE operations lane by lane. */
typedef struct v4 {
    float f[4];
} v4;
typedef struct m4 {
    int m[4];
} m4;
#define V4_KIND "bvh4-portable"
#define V4_MAP(expr)                                                                              \
    v4 r;                                                                                         \
    for (int i = 0; i < 4; i++)                                                                   \
        r.f[i] = (expr);                                                                          \
    return r
#define M4_MAP(expr)                                                                              \
    m4 r;                                                                                         \
    for (int i = 0; i < 4; i++)                                                                   \
        r.m[i] = (expr);                                                                          \
    return r
static inline v4 v4_load(const float *p) { V4_MAP(p[i]); }
static inline v4 v4_set1(float x) { V4_MAP(x); }
static inline v4 v4_add(v4 a, v4 b) { V4_MAP(a.f[i] + b.f[i]); }
static inline v4 v4_sub(v4 a, v4 b) { V4_MAP(a.f[i] - b.f[i]); }
static inline v4 v4_mul(v4 a, v4 b) { V4_MAP(a.f[i] * b.f[i]); }
static inline v4 v4_div(v4 a, v4 b) { V4_MAP(a.f[i] / b.f[i]); }
static inline v4 v4_max(v4 cand, v4 acc) { V4_MAP(cand.f[i] > acc.f[i] ? cand.f[i] : acc.f[i]); }
static inline v4 v4_min(v4 cand, v4 acc) { V4_MAP(cand.f[i] < acc.f[i] ? cand.f[i] : acc.f[i]); }
static inline m4 v4_le(v4 a, v4 b) { M4_MAP(a.f[i] <= b.f[i]); }
static inline m4 v4_ge(v4 a, v4 b) { M4_MAP(a.f[i] >= b.f[i]); }
static inline m4 v4_lt(v4 a, v4 b) { M4_MAP(a.f[i] < b.f[i]); }
static inline m4 v4_gt(v4 a, v4 b) { M4_MAP(a.f[i] > b.f[i]); }
static inline m4 v4_eq(v4 a, v4 b) { M4_MAP(a.f[i] == b.f[i]); }
static inline m4 v4_neq(v4 a, v4 b) { M4_MAP(a.f[i] != b.f[i]); }
static inline m4 m4_or(m4 a, m4 b) { M4_MAP(a.m[i] | b.m[i]); }
static inline m4 m4_and(m4 a, m4 b) { M4_MAP(a.m[i] & b.m[i]); }
static inline m4 m4_andnot(m4 a, m4 b) { M4_MAP((!a.m[i]) & b.m[i]); }
static inline int m4_bits(m4 a) { return a.m[0] | a.m[1] << 1 | a.m[2] << 2 | a.m[3] << 3; }
static inline void v4_store(float *p, v4 a)
{
    for (int i = 0; i < 4; i++)
        p[i] = a.f[i];
}
#endif


/* Per-ray broadcast constants of the SIMD triangle test. */
typedef struct tri_consts {
    v4 ox, oy, oz, sx, sy, sz;
    unsigned fx, fy, fz; /* float offsets of axes kx, ky, kz in a vertex of a pack */
} tri_consts;

/* Lane l of a pack as a stored-triangle record (TRACE_TRI_FLOATS). */
static inline void pack_tri(const trace_tri4 *q, int l, float r[TRACE_TRI_FLOATS])
{
    for (int a = 0; a < 3; a++) {
        for (int j = 0; j < 3; j++)
            r[4 * a + j] = q->v[j][a][l];
        r[4 * a + 3] = 0.0f;
    }
}

/* The watertight test on four triangles at once, lane by lane the same
 * operations as trace_tri_hit; lanes where an edge function is exactly 0 go
 * through trace_tri_hit itself (for its double-precision recomputation). */
TRACE_INLINE int leaf4(const trace_tri4 *packs, const trace_rs *s, const tri_consts *k,
                       uint32_t first, uint32_t cnt, trace_best *b, int any_hit,
                       trace_counters *c)
{
    const v4 zero = v4_set1(0.0f), one = v4_set1(1.0f);
    for (uint32_t p = 0; p < cnt; p += 4) {
        const trace_tri4 *q = &packs[first + p / 4];
        const float *f = &q->v[0][0][0];
        if (c)
            c->tris += cnt - p < 4 ? cnt - p : 4;
        v4 ax0 = v4_sub(v4_load(f + k->fx), k->ox), ay0 = v4_sub(v4_load(f + k->fy), k->oy);
        v4 az0 = v4_sub(v4_load(f + k->fz), k->oz);
        v4 bx0 = v4_sub(v4_load(f + 12 + k->fx), k->ox), by0 = v4_sub(v4_load(f + 12 + k->fy), k->oy);
        v4 bz0 = v4_sub(v4_load(f + 12 + k->fz), k->oz);
        v4 cx0 = v4_sub(v4_load(f + 24 + k->fx), k->ox), cy0 = v4_sub(v4_load(f + 24 + k->fy), k->oy);
        v4 cz0 = v4_sub(v4_load(f + 24 + k->fz), k->oz);
        v4 ax = v4_sub(ax0, v4_mul(k->sx, az0)), ay = v4_sub(ay0, v4_mul(k->sy, az0));
        v4 bx = v4_sub(bx0, v4_mul(k->sx, bz0)), by = v4_sub(by0, v4_mul(k->sy, bz0));
        v4 cx = v4_sub(cx0, v4_mul(k->sx, cz0)), cy = v4_sub(cy0, v4_mul(k->sy, cz0));
        v4 eu = v4_sub(v4_mul(cx, by), v4_mul(cy, bx));
        v4 ev = v4_sub(v4_mul(ax, cy), v4_mul(ay, cx));
        v4 ew = v4_sub(v4_mul(bx, ay), v4_mul(by, ax));
        int zbits = m4_bits(m4_or(m4_or(v4_eq(eu, zero), v4_eq(ev, zero)), v4_eq(ew, zero)));
        m4 neg = m4_or(m4_or(v4_lt(eu, zero), v4_lt(ev, zero)), v4_lt(ew, zero));
        m4 pos = m4_or(m4_or(v4_gt(eu, zero), v4_gt(ev, zero)), v4_gt(ew, zero));
        m4 inside = m4_andnot(m4_and(neg, pos), m4_or(neg, pos)); /* one sign, not all zero */
        if (!(m4_bits(inside) & ~zbits) && !zbits)
            continue;
        v4 det = v4_add(v4_add(eu, ev), ew);
        v4 T = v4_add(v4_add(v4_mul(eu, v4_mul(k->sz, az0)), v4_mul(ev, v4_mul(k->sz, bz0))),
                      v4_mul(ew, v4_mul(k->sz, cz0)));
        v4 rcp = v4_div(one, det);
        v4 t = v4_mul(T, rcp);
        m4 ok = m4_and(m4_and(inside, v4_neq(det, zero)),
                       m4_and(v4_ge(t, zero), v4_le(t, v4_set1(b->t))));
        int bits = m4_bits(ok) & ~zbits;
        zbits &= (int)(cnt - p >= 4 ? 15u : (1u << (cnt - p)) - 1u);
        if (!bits && !zbits)
            continue;
        float ts[4], us[4], ws[4];
        v4_store(ts, t);
        v4_store(us, v4_mul(ev, rcp));
        v4_store(ws, v4_mul(ew, rcp));
        for (int l = 0; l < 4; l++) {
            float v[TRACE_TRI_FLOATS], tt, u, w;
            if (bits >> l & 1) {
                tt = ts[l] + 0.0f;
                u = us[l];
                w = ws[l];
                if (tt > b->t)
                    continue;
                pack_tri(q, l, v);
            } else if (zbits >> l & 1) {
                pack_tri(q, l, v);
                if (!trace_tri_hit(s, v, b->t, &tt, &u, &w))
                    continue;
            } else {
                continue;
            }
            if (trace_offer(s, v, q->id[l], tt, u, w, b) && any_hit)
                return 1;
        }
    }
    return 0;
}


/* The per-ray constants of the pack test. */
TRACE_INLINE void tri_consts_init(tri_consts *k, const trace_rs *s)
{
    k->ox = v4_set1(s->okx);
    k->oy = v4_set1(s->oky);
    k->oz = v4_set1(s->okz);
    k->sx = v4_set1(s->sx);
    k->sy = v4_set1(s->sy);
    k->sz = v4_set1(s->sz);
    k->fx = 4u * s->kx;
    k->fy = 4u * s->ky;
    k->fz = 4u * s->kz;
}

#endif
