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

/* Robust slab test against [0, min(far, tcull)] given the box's near and far
 * planes per axis (chosen by the sign of the ray's direction, see
 * trace_rs.neg). NaN-ignoring min/max (`cand > acc ? cand : acc`, the
 * semantics of SSE maxps/minps with the accumulator second): a slab distance
 * 0 * inf = NaN, from an axis-parallel ray whose origin lies on the slab
 * plane, leaves that axis unconstrained. The rounded result is monotonic in
 * the box: a box containing another passes whenever the other passes. Writes
 * the entry distance. */
TRACE_INLINE int trace_slab(float nx, float ny, float nz, float fx, float fy, float fz,
                            const trace_rs *s, float tcull, float *tnear)
{
    float tnx = (nx - s->o[0]) * s->inv[0], tfx = (fx - s->o[0]) * s->inv[0];
    float tny = (ny - s->o[1]) * s->inv[1], tfy = (fy - s->o[1]) * s->inv[1];
    float tnz = (nz - s->o[2]) * s->inv[2], tfz = (fz - s->o[2]) * s->inv[2];
    float tn = tnx > 0.0f ? tnx : 0.0f;
    tn = tny > tn ? tny : tn;
    tn = tnz > tn ? tnz : tn;
    float tf = tfx < INFINITY ? tfx : INFINITY;
    tf = tfy < tf ? tfy : tf;
    tf = tfz < tf ? tfz : tf;
    tf = tf * TRACE_IZE_SCALE;
    tf = tf < tcull ? tf : tcull;
    *tnear = tn;
    return tn <= tf;
}

/* The slab test of a box stored as lo xyz, hi xyz. */
TRACE_INLINE int trace_box_hit(const float *b, const trace_rs *s, float tcull, float *tnear)
{
    return trace_slab(b[s->neg[0] ? 3 : 0], b[s->neg[1] ? 4 : 1], b[s->neg[2] ? 5 : 2],
                      b[s->neg[0] ? 0 : 3], b[s->neg[1] ? 1 : 4], b[s->neg[2] ? 2 : 5], s, tcull,
                      tnear);
}

/* The slab test of a triangle's own bounding box (vertices v[0..8]). */
TRACE_INLINE int trace_tri_box_hit(const float *v, const trace_rs *s, float tcull)
{
    float b[6], tn;
    for (int k = 0; k < 3; k++) {
        float lo = v[k] < v[3 + k] ? v[k] : v[3 + k], hi = v[k] > v[3 + k] ? v[k] : v[3 + k];
        b[k] = v[6 + k] < lo ? v[6 + k] : lo;
        b[3 + k] = v[6 + k] > hi ? v[6 + k] : hi;
    }
    return trace_box_hit(b, s, tcull, &tn);
}

#endif
