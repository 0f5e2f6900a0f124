/* trace_pack4.h - internal to the tracer: four-lane float vectors (SSE2
 * intrinsics when the compiler targets SSE2, otherwise a portable scalar
 * emulation of the same lane operations) and the watertight test of a pack
 * of four triangles (trace_packtest.h) for the 4-wide traversal
 * (trace_wide.c). Define TRACE_PORTABLE before the first include to get the
 * emulation on any CPU (tests do). */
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


/* The pack test on four lanes: tri_consts, tri_consts_init, leaf4. */
#define PT_LANES 4
#define PT_PACK trace_tri4
#define PT_CONSTS tri_consts
#define PT_INIT tri_consts_init
#define PT_LEAF leaf4
#define PT_FN TRACE_INLINE
#define PT_V v4
#define PT_M m4
#define V(op) v4_##op
#define M(op) m4_##op
#include "trace_packtest.h"
#undef V
#undef M

#endif
