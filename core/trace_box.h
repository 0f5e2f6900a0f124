/* trace_box.h - internal to the tracer: the robust ray/box slab test
 * (Ize, "Robust BVH Ray Traversal", JCGT 2013), inline for the traversal loops.
 * The SIMD versions (trace.c, trace_wide.c, trace_wide8.c) perform the same
 * operations and take the same NaN-ignoring minima and maxima (as a pairwise
 * tree, which gives the same values), so all give the same answers. */
#ifndef BVH_TRACE_BOX_H
#define BVH_TRACE_BOX_H

#include <math.h>

#include "trace_tri.h"

/* Robust slab test (far planes through invf, the Ize scaling: trace_tri.h)
 * against [0, min(far, tcull)] given the box's near and far planes per axis
 * (chosen by the sign of the ray's direction, see trace_rs.neg). NaN-ignoring
 * min/max (`cand > acc ? cand : acc`, the semantics of SSE maxps/minps with
 * the accumulator second): a slab distance 0 * inf = NaN, from an
 * axis-parallel ray whose origin lies on the slab plane, leaves that axis
 * unconstrained. The rounded result is monotonic in the box: a box containing
 * another passes whenever the other passes. Writes the entry distance. */
TRACE_INLINE int trace_slab(float nx, float ny, float nz, float fx, float fy, float fz,
                            const trace_rs *s, float tcull, float *tnear)
{
    float tnx = (nx - s->o[0]) * s->inv[0], tfx = (fx - s->o[0]) * s->invf[0];
    float tny = (ny - s->o[1]) * s->inv[1], tfy = (fy - s->o[1]) * s->invf[1];
    float tnz = (nz - s->o[2]) * s->inv[2], tfz = (fz - s->o[2]) * s->invf[2];
    float tn = tnx > 0.0f ? tnx : 0.0f;
    tn = tny > tn ? tny : tn;
    tn = tnz > tn ? tnz : tn;
    float tf = tfx < tcull ? tfx : tcull;
    tf = tfy < tf ? tfy : tf;
    tf = tfz < tf ? tfz : tf;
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

/* The slab test of a stored triangle's own bounding box (record r,
 * TRACE_TRI_FLOATS). */
TRACE_INLINE int trace_tri_box_hit(const float *r, const trace_rs *s, float tcull)
{
    float b[6], tn;
    for (int k = 0; k < 3; k++) {
        const float *q = r + 4 * k;
        float lo = q[0] < q[1] ? q[0] : q[1], hi = q[0] > q[1] ? q[0] : q[1];
        b[k] = q[2] < lo ? q[2] : lo;
        b[3 + k] = q[2] > hi ? q[2] : hi;
    }
    return trace_box_hit(b, s, tcull, &tn);
}

#endif
