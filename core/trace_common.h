/* trace_common.h - internal to the tracer: the running best hit and the leaf
 * loop shared by the binary (trace.c) and 4-wide (trace_wide.c) traversals.
 *
 * Why every traversal returns the same hit: a triangle is accepted when the
 * watertight test gives 0 <= t <= tmax and its leaf box's computed entry
 * distance tn satisfies tn <= t * TRACE_CULL; the answer is the accepted
 * triangle with the smallest (t, mesh index). A box is skipped only when its
 * computed entry exceeds best_t * TRACE_CULL (or its own far distance). An
 * accepted triangle X with t_X <= best_t therefore has a leaf box that passes
 * at every culling distance the traversal ever uses, and so do all boxes
 * containing that leaf box (the rounded slab distances are monotonic in the
 * box planes). So every traversal visits the winner, whatever its order, and
 * the winner does not depend on which other triangles were tested. */
#ifndef BVH_TRACE_COMMON_H
#define BVH_TRACE_COMMON_H

#include <math.h>
#include <stdint.h>

#include "trace.h"
#include "trace_box.h"
#include "trace_tri.h"

#if defined(__GNUC__)
#define TRACE_INLINE static inline __attribute__((always_inline))
#else
#define TRACE_INLINE static inline
#endif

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

/* Tests the cnt stored triangles from first; the leaf box's entry was tn.
 * Returns 1 when any_hit and a triangle was accepted. */
TRACE_INLINE int trace_leaf(const trace_bvh *tb, const trace_rs *s, uint32_t first, uint32_t cnt,
                            float tn, trace_best *b, int any_hit, trace_counters *c)
{
    const float *v = tb->tv + 9 * (size_t)first;
    for (uint32_t i = 0; i < cnt; i++, v += 9) {
        float t, u, w;
        if (c)
            c->tris++;
        if (!trace_tri_hit(s, v, b->t, &t, &u, &w) || !(tn <= t * TRACE_CULL))
            continue;
        uint32_t id = tb->tid[first + i];
        if (t < b->t || id < b->tri) {
            b->t = t;
            b->u = u;
            b->v = w;
            b->tri = id;
            b->tcull = t * TRACE_CULL;
            if (any_hit)
                return 1;
        }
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
