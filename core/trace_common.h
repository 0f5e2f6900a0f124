/* trace_common.h - internal to the tracer: the running best hit (shared by
 * every traversal) and the leaf loop of the binary ones (trace.c).
 *
 * Why every traversal returns the same hit: a triangle X is accepted when the
 * watertight test gives 0 <= t_X <= tmax and the slab test of X's own
 * bounding box passes with culling distance t_X * TRACE_CULL; the answer is
 * the accepted triangle with the smallest (t, mesh index). A traversal skips
 * a box only when the same slab test fails at its current culling distance
 * best_t * TRACE_CULL >= t_X * TRACE_CULL for the winner X. The slab test is
 * monotonic in the box and in the culling distance, and every box on the way
 * to X contains X's own box, so every traversal, in any order and over any
 * layout whose boxes contain their triangles, reaches X; and X is the same
 * whichever other triangles were tested. The triangle test and the slab test
 * compute the same IEEE operations in scalar and SIMD code. (The slab test's
 * culling distance enters only as one more candidate of the far minimum, so
 * the monotonicity holds.) */
#ifndef BVH_TRACE_COMMON_H
#define BVH_TRACE_COMMON_H

#include <math.h>
#include <stdint.h>

#include "trace.h"
#include "trace_box.h"
#include "trace_tri.h"

typedef struct trace_best {
    float t, u, v;
    uint32_t tri;  /* UINT32_MAX while nothing is accepted */
    float tcull;   /* t * TRACE_CULL */
} trace_best;

static inline void trace_best_init(trace_best *b, const trace_rs *s)
{
    b->t = s->tmax;
    b->u = b->v = 0.0f;
    b->tri = UINT32_MAX;
    b->tcull = s->tmax * TRACE_CULL;
}

/* Offers triangle id (record r) hit at t <= b->t with barycentrics u, w;
 * returns 1 when it becomes the best hit. */
TRACE_INLINE int trace_offer(const trace_rs *s, const float *r, uint32_t id, float t, float u,
                             float w, trace_best *b)
{
    if (!(t < b->t || id < b->tri))
        return 0;
    if (!trace_tri_box_hit(r, s, t * TRACE_CULL))
        return 0;
    b->t = t;
    b->u = u;
    b->v = w;
    b->tri = id;
    b->tcull = t * TRACE_CULL;
    return 1;
}

/* The triangle test of the binary traversals: trace_tri_hit1 (SSE) when
 * the compiler targets SSE2, trace_tri_hit otherwise. */
#ifdef TRACE_TRI_SSE
typedef trace_tri1_consts trace_leaf_consts;
#define trace_leaf_consts_init trace_tri1_init
#define TRACE_LEAF_TRI(s, k, r, tlim, t, u, w) trace_tri_hit1(s, k, r, tlim, t, u, w)
#else
typedef int trace_leaf_consts;
static inline void trace_leaf_consts_init(trace_leaf_consts *k, const trace_rs *s)
{
    (void)s;
    *k = 0;
}
#define TRACE_LEAF_TRI(s, k, r, tlim, t, u, w) ((void)(k), trace_tri_hit(s, r, tlim, t, u, w))
#endif

/* Tests the cnt stored triangles (tv, tid) from first. Returns 1 when
 * any_hit and a triangle was accepted. */
TRACE_INLINE int trace_leaf(const trace_bvh *tb, const trace_rs *s, const trace_leaf_consts *k,
                            uint32_t first, uint32_t cnt, trace_best *b, int any_hit,
                            trace_counters *c)
{
    const float *r = tb->tv + TRACE_TRI_FLOATS * (size_t)first;
    for (uint32_t i = 0; i < cnt; i++, r += TRACE_TRI_FLOATS) {
        float t, u, w;
        if (c)
            c->tris++;
        if (TRACE_LEAF_TRI(s, k, r, b->t, &t, &u, &w) &&
            trace_offer(s, r, tb->tid[first + i], t, u, w, b) && any_hit)
            return 1;
    }
    return 0;
}

/* Writes the answer in the caller's units; returns 1 on a hit. */
static inline int trace_best_out(const trace_best *b, const trace_rs *s, trace_hit *h)
{
    int hit = b->tri != UINT32_MAX;
    if (h) {
        h->tri = b->tri;
        h->t = hit ? (s->texp ? ldexpf(b->t, s->texp) : b->t) : INFINITY;
        h->u = hit ? b->u : 0.0f;
        h->v = hit ? b->v : 0.0f;
    }
    return hit;
}

static inline int trace_miss(trace_hit *h)
{
    if (h) {
        h->tri = UINT32_MAX;
        h->t = INFINITY;
        h->u = h->v = 0.0f;
    }
    return 0;
}

#endif
