/* trace_box.h - internal to the tracer: the robust ray/box slab test
 * (Ize, "Robust BVH Ray Traversal", JCGT 2013), inline for the traversal loops.
 * The 4-wide SIMD version in trace_wide.c performs the same operations in the
 * same order, so both give bit-identical answers. */
#ifndef BVH_TRACE_BOX_H
#define BVH_TRACE_BOX_H

#include <math.h>

#include "trace_tri.h"

/* Ize 2013: the far slab distance is multiplied by 1 + 2*gamma(3), gamma(n) =
 * n*u / (1 - n*u), u = 2^-24. 1 + 2*gamma(3) = 1 + 3.58e-7 is not a float;
 * the next float above it, 1 + 2^-21, keeps the test conservative. */
#define TRACE_IZE_SCALE (1.0f + 1.0f / 2097152.0f)

/* Robust slab test of one box (lo xyz, hi xyz) against [0, min(far, tcull)].
 * NaN-ignoring min/max (`cand > acc ? cand : acc`, the same semantics as SSE
 * maxps/minps with the accumulator second): a slab distance 0 * inf = NaN,
 * from an axis-parallel ray whose origin lies on the slab plane, leaves the
 * interval unconstrained on that axis. Writes the entry distance. */
static inline int trace_box_hit(const float *b, const trace_rs *s, float tcull, float *tnear)
{
    float tn = 0.0f, tf = INFINITY;
    for (int k = 0; k < 3; k++) {
        float n = (b[s->nearo[k]] - s->o[k]) * s->inv[k];
        float f = (b[s->faro[k]] - s->o[k]) * s->inv[k];
        tn = n > tn ? n : tn;
        tf = f < tf ? f : tf;
    }
    tf = tf * TRACE_IZE_SCALE;
    tf = tf < tcull ? tf : tcull;
    *tnear = tn;
    return tn <= tf;
}

#endif
